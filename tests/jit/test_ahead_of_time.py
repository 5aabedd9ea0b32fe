"""The agent's kernels compiled ahead of time (visswarm_fly/jit, `make` builds them).

The build's own exercise (every bundled mission's agent 1 through each path of its step:
roles, neighbour counts, obstacles in view or not, outsiders) runs in a process with
`VISSWARM_FLY_KERNELS=ahead` and here under numba's JIT: the world accelerations must be
the same bits, with numba never imported there and nothing run as Python. A missing or
stale build fails these tests (`make` builds it), it never skips them.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from visswarm_fly.build_kernels import bundled_missions, exercise
from visswarm_fly.jit import ahead
from visswarm_fly.jit.ahead import ArgumentType, CompiledEntry

SEEDS = (0, 1, 2)

_AHEAD_RUN = """
import pickle, sys
from visswarm_fly.build_kernels import bundled_missions, exercise
from visswarm_fly.jit import ahead
from visswarm_fly.jit.compiler import MODE
runs = [exercise(mission, seed) for mission in bundled_missions() for seed in {seeds}]
loaded = sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite'))
pickle.dump((MODE, loaded, ahead.python_calls(), runs), open(sys.argv[1], 'wb'))
"""


def test_the_compiled_agent_step_is_the_jit_step_bit_for_bit(tmp_path: Path) -> None:
    out = tmp_path / "ahead.pickle"
    env = dict(os.environ, VISSWARM_FLY_KERNELS="ahead")
    done = subprocess.run([sys.executable, "-c", _AHEAD_RUN.format(seeds=SEEDS), str(out)],
                          env=env, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    with out.open("rb") as stream:
        mode, loaded, python_calls, runs = pickle.load(stream)
    assert mode == "ahead"
    assert loaded == [], "numba or llvmlite was imported in ahead mode"
    assert python_calls == {}, "a kernel of the agent's step ran as Python"
    assert "not compiled ahead of time" not in done.stderr
    expected = [exercise(mission, seed) for mission in bundled_missions() for seed in SEEDS]
    assert len(runs) == len(expected) >= 13 * len(SEEDS)
    steps = 0
    for got, want in zip(runs, expected, strict=True):
        assert got == want
        steps += len(want)
    accelerations = np.frombuffer(b"".join(b for run in expected for b in run)).reshape(-1, 3)
    assert steps == len(accelerations) >= 13 * len(SEEDS) * 32
    # the exercise means something: most steps push, and not alike (missions with the same
    # controller settings repeat each other's steps for a seed)
    assert np.count_nonzero(np.linalg.norm(accelerations, axis=1) > 1e-6) > 0.9 * steps
    assert len(np.unique(accelerations, axis=0)) > 0.5 * steps


def test_the_build_is_current() -> None:
    manifest = json.loads(ahead.MANIFEST.read_text())
    assert manifest["digest"] == ahead.build_digest(), "stale: run `make`"
    names = set(manifest["functions"])
    assert "visswarm_fly.core.swarm_controller.see_and_react" in names
    assert "visswarm_fly.core.semantic_laws.respond" in names


def test_a_stale_build_is_refused(tmp_path: Path) -> None:
    stale = tmp_path / "_kernels.json"
    data = json.loads(ahead.MANIFEST.read_text())
    data["digest"] = "0" * 64
    stale.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="stale"):
        ahead.read_manifest(stale)


def test_without_a_build_ahead_is_an_error_and_auto_falls_back_saying_why(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(ahead, "MANIFEST", tmp_path / "_kernels.json")
    with pytest.raises(RuntimeError, match="no kernels compiled ahead of time"):
        ahead.load(required=True)
    assert ahead.load(required=False) is None
    said = capsys.readouterr().err.strip().splitlines()
    assert len(said) == 1 and "numba compiles them" in said[0], said


def test_the_agent_refuses_an_unknown_mode_in_one_line(tmp_path: Path) -> None:
    env = dict(os.environ, VISSWARM_FLY_KERNELS="sometimes")
    done = subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "agent", "--id", "1", "--insecure",
         "--connect", "udpin://127.0.0.1:14999", "--swarm", "ahead-test"],
        env=env, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2, done.stderr[-2000:]
    lines = done.stderr.strip().splitlines()
    assert "VISSWARM_FLY_KERNELS" in lines[-1] and "must be one of" in lines[-1], lines


def _entry(*types: ArgumentType) -> CompiledEntry:
    return CompiledEntry("m.f", [(types, lambda *args: "native")])


def test_an_argument_unlike_the_compiled_signature_never_reaches_native_code() -> None:
    matrix = ArgumentType("float64", 2)
    entry = _entry(matrix, ArgumentType("int64"), ArgumentType("float64"))
    good = np.zeros((2, 3))
    assert entry(good, 3, 0.5) == "native"
    assert entry(good, np.int64(3), np.float64(0.5)) == "native"
    for bad in (good.astype(np.float32), good.T, np.zeros(6), good.tolist(),
                np.zeros((2, 3), dtype=np.int64)):
        with pytest.raises(TypeError, match=r"m\.f: compiled ahead of time for"):
            entry(bad, 3, 0.5)
    frozen = good.copy()
    frozen.flags.writeable = False
    with pytest.raises(TypeError):
        entry(frozen, 3, 0.5)  # compiled for a writable array
    assert _entry(ArgumentType("float64", 2, readonly=True))(frozen) == "native"
    for bad_int in (True, 3.0, np.int32(3)):
        with pytest.raises(TypeError):
            entry(good, bad_int, 0.5)
    for bad_float in (1, True, np.float32(0.5)):
        with pytest.raises(TypeError):
            entry(good, 3, bad_float)
    with pytest.raises(TypeError):
        entry(good, 3)
