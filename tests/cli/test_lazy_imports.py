"""`visswarm-fly sim` loads only what a simulation needs (start-up to the first
tick): not the SITL's kernels, MAVSDK, Zenoh or the security code, and not scipy when no
agent has a detection range (scipy's k-d tree serves ranged runs only). A fresh
interpreter, so that what other tests imported does not count."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# numba itself imports scipy.linalg (for BLAS), so scipy's top level is always there.
UNWANTED = ("visswarm_fly.sitl", "mavsdk", "zenoh", "visswarm_fly.security", "scipy.spatial")

PROBE = """
import json, sys
from visswarm_fly.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as done:  # --help
    code = done.code
loaded = sorted({".".join(name.split(".")[:2]) for name in sys.modules})
print(json.dumps({"code": code, "loaded": loaded}))
"""


def _loaded(argv: list[str]) -> tuple[int, set[str]]:
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, check=False,
        cwd=ROOT, timeout=600,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.splitlines()[-1])
    return int(result["code"]), set(result["loaded"]) | {
        name.split(".")[0] for name in result["loaded"]
    }


def test_a_short_sim_run_loads_no_unrelated_modules(tmp_path: Path) -> None:
    out = tmp_path / "run"
    code, loaded = _loaded(
        ["sim", str(ROOT / "mission" / "shared-goal.yaml"), "--duration", "0.1", "--out", str(out)]
    )
    assert code == 0
    assert (out / "metrics.png").is_file()  # the plots were drawn
    assert "numba" in loaded and "matplotlib" in loaded  # the probe sees what was loaded
    assert not loaded & set(UNWANTED), sorted(loaded & set(UNWANTED))


def test_top_and_sim_help_load_no_subcommand_but_sims() -> None:
    code, loaded = _loaded(["--help"])
    assert code == 0
    assert not {name for name in loaded if name.startswith("visswarm_fly.")} & {
        "visswarm_fly.sim",
        "visswarm_fly.sitl",
        "visswarm_fly.agent",
        "visswarm_fly.ground",
    }
    code, loaded = _loaded(["sim", "--help"])
    assert code == 0
    assert "visswarm_fly.sim" in loaded
    assert not loaded & {*UNWANTED, "numba", "visswarm_fly.agent", "visswarm_fly.ground"}


def test_the_agent_s_command_line_starts_no_thread_before_its_stop_signals_are_blocked() -> None:
    """`visswarm-fly agent` blocks SIGTERM/SIGINT in every thread first thing; a module that
    starts a thread on import (numpy's BLAS pool) imported before that would let the signal
    kill the process instead of stopping it in order (tests/agent/test_stop_signals.py)."""
    code, loaded = _loaded(["agent", "--help"])
    assert code == 0
    assert "visswarm_fly.agent" in loaded  # its command line was built
    assert "numpy" not in loaded, sorted(n for n in loaded if n.startswith("visswarm_fly."))
