"""The demo, flown for real, and what you rehearse is what you fly.

`visswarm-fly demo` as a user runs it (the bundled 5-agent mission, secured: SITL stub,
onboard agents and ground station as separate processes, real MAVSDK, real Zenoh with TLS,
access control and signatures on loopback, the shipped timeouts) must fly safely and
completely; and its flight must agree with the same mission rehearsed over five seeds (the
same code on virtual time) within the parity bounds (tests/parity/bounds.py: the same steps
in the same order, each within 3 s; min d_min within 25 % and mean d_avgmin within 10 % of
the seeds' range; the final centre of mass within 1.5 m of a seed's; no refusal). The rehearsal in
turn agrees with the simulator (tests/rehearsal/test_parity.py), where the other parity
missions are rehearsed.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from tests.ground.flight_logs import assert_no_traceback
from tests.parity import missions
from tests.parity.bounds import SEEDS, assert_parity
from tests.rehearsal.test_parity import rehearse
from visswarm_fly.launch.local_flight import warm_up

pytestmark = [pytest.mark.integration, pytest.mark.slow]

DEMO_STEPS = ["hold the row", "shared goal", "release 2 and 4", "leaders lead back",
              "all home", "land"]


def _lowest_priority() -> None:
    os.nice(19)  # the rehearsals wait for CPU the flight leaves (they run on virtual time)


def _rehearse_seed(root: Path, seed: int) -> dict[str, Any]:
    return rehearse(missions.demo(), root / f"rehearsal-{seed}", seed)


@pytest.mark.timeout(600)
def test_the_demo_flies_safely_and_what_its_rehearsal_rehearsed(tmp_path: Path) -> None:
    # The core's compiled kernels in the on-disk cache first: on a fresh install each agent
    # would compile them at start, its Zenoh callbacks kept waiting past every command's
    # age limit for the half minute it takes (first-start time is a footprint question).
    warm_up(tmp_path / "warm-up", missions.demo())
    # The rehearsals in another process at the lowest priority while the demo flies.
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_lowest_priority) as pool:
        rehearsing = [pool.submit(_rehearse_seed, tmp_path, seed) for seed in SEEDS]
        out = tmp_path / "demo"
        done = subprocess.run([sys.executable, "-m", "visswarm_fly.cli", "demo", "--out",
                               str(out)], capture_output=True, text=True, timeout=400)
        rehearsals = [r.result(timeout=300) for r in rehearsing]
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "flight safe: yes" in done.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pairs_below_3m"] == 0 and summary["landed"] and summary["disarmed"]
    assert summary["agents"] == 5 and summary["outcome"] == "completed"
    assert summary["exit_status"] == 0
    assert_no_traceback(out)  # no `write to closed file` from late pose callbacks, or any other
    # Pre-flight, nothing was dropped anywhere (the station's own hand-out included).
    dropped = summary["preflight_dropped"]
    assert len(dropped) == 5 and not any(n for d in dropped.values() for n in d.values()), dropped
    for name in ("trajectory.csv", "metrics.csv", "metrics.png", "mission.yaml"):
        assert (out / name).is_file()
    # A watchdog that held an agent is a failed demo, never a skipped check.
    assert not any("watchdog" in e for e in summary["agent_errors"].values()), summary[
        "agent_errors"]
    fired = {s["name"]: s for s in summary["steps_fired"]}
    assert list(fired) == DEMO_STEPS
    # The centre of mass reached each target: both `until` steps fired on their condition.
    assert fired["release 2 and 4"]["how"] == fired["land"]["how"] == "condition"
    assert_parity("the demo flown", summary, rehearsals)
