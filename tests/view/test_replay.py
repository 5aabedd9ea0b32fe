"""The replay's data, without a browser: the grid, the violations, the timeline, the
payload's encoding (decoded here the way the page decodes it) and the `view` command's
refusals."""

from __future__ import annotations

import base64
import gzip
import json
from pathlib import Path

import numpy as np

from tests.cli.invoke import assert_refused, invoke
from tests.view.conftest import trajectory_at
from visswarm_fly.view import timeline
from visswarm_fly.view.payload import ABSENT, FLAG_LEADER, FLAG_VIOLATION, agent_flags, payload
from visswarm_fly.view.replay import load_replay


def _unpack(text: str, dtype: str) -> np.ndarray:
    return np.frombuffer(gzip.decompress(base64.b64decode(text)), dtype=dtype)


def test_grid_positions_are_the_trajectory_rows_at_those_times(sim_run: Path) -> None:
    replay = load_replay(sim_run, rate=10.0)
    assert replay.ids == (1, 2, 3, 4)
    assert replay.frames == 81  # 0 .. 8 s at 10 Hz
    for t in (0.0, 2.5, 8.0):
        rows = trajectory_at(sim_run, t)
        k = replay.frame_of(t)
        for i, agent in enumerate(replay.ids):
            assert np.allclose(replay.positions[k, i], rows[agent], atol=1e-9)


def test_the_violation_is_found_where_the_trajectory_has_it(sim_run: Path) -> None:
    replay = load_replay(sim_run)
    assert len(replay.violations)
    assert {(int(a), int(b)) for _, a, b in replay.violations} == {(0, 1)}  # agents 1 and 2
    for frame, a, b in replay.violations.tolist():
        assert np.linalg.norm(replay.positions[frame, a] - replay.positions[frame, b]) < 3.0
    summary = json.loads((sim_run / "summary.json").read_text())
    assert summary["close_pairs"] == [[1, 2]]


def test_the_payload_decodes_to_the_positions_within_half_a_quantum(sim_run: Path) -> None:
    replay = load_replay(sim_run)
    data = payload(replay)
    deltas = _unpack(data["positions"], "<u2").reshape(replay.frames, len(replay.ids), 3)
    codes = np.cumsum(deltas.astype(np.uint64), axis=0) % 65536  # the page's running sum
    assert not (codes == ABSENT).any()
    decoded = np.asarray(data["lo"]) + codes * np.asarray(data["q"])
    assert np.abs(decoded - replay.positions).max() <= max(data["q"]) / 2 + 1e-9
    assert max(data["q"]) <= 0.01  # < 1 cm steps for a run of this size
    flags = _unpack(data["flags"], "u1").reshape(replay.frames, len(replay.ids))
    assert (flags == agent_flags(replay)).all()
    assert flags[0, 0] & FLAG_VIOLATION and flags[0, 1] & FLAG_VIOLATION
    assert flags[20, 0] & FLAG_LEADER and not flags[40, 0] & FLAG_LEADER  # released at 3 s
    metrics = _unpack(data["metrics"], "<f4").reshape(-1, 5)
    assert np.allclose(metrics, replay.metrics, equal_nan=True, rtol=1e-6, atol=1e-5)


def test_roles_and_states_from_steps_and_a_flight_record() -> None:
    ids = (1, 2, 3)
    summary = {
        "steps_fired": [
            {"index": 0, "time": 1.0, "how": "at",
             "target": {"agents": [1, 2], "position": [0, 0, 1]}},
            {"index": 1, "time": 4.0, "how": "after", "name": "let 2 go",
             "release": {"agents": [2]}},
        ],
        "commands": [
            {"t": 2.0, "kind": "failsafe", "target": 3, "own": False},
            {"t": 3.0, "kind": "resume", "target": 3, "seq": 5,
             "acks": {"3": {"accepted": True, "reason": ""}}},
            {"t": 5.0, "kind": "land", "target": "all", "seq": 6,
             "acks": {"1": {"accepted": True, "reason": ""},
                      "2": {"accepted": False, "reason": "x"}}},
            {"t": None, "kind": "hold", "target": "all"},  # before swarm on: no mission time
        ],
    }
    roles = timeline.role_changes(summary, ids)
    assert [(c.t, c.agent, c.value) for c in roles] == [
        (1.0, 1, "leader"), (1.0, 2, "leader"), (4.0, 2, "follower"),
    ]
    states = timeline.state_changes(summary, ids)
    assert [(c.t, c.agent, c.value) for c in states] == [
        (2.0, 3, "failsafe"), (3.0, 3, "swarm"), (5.0, 1, "landing"), (5.0, 3, "landing"),
    ]
    assert [m.label for m in timeline.step_marks(summary)] == ["0: at", "1: let 2 go"]


def test_view_refuses_a_missing_run_and_a_wrong_suffix(tmp_path: Path, sim_run: Path) -> None:
    line = assert_refused(invoke(["view", str(tmp_path / "nothing")]), ["view"])
    assert "nothing" in line
    line = assert_refused(invoke(["view", str(sim_run), "-o", str(tmp_path / "x.png")]), ["view"])
    assert ".html" in line
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "trajectory.csv").write_text("t,id,x\n1,2,3\n")
    (tmp_path / "broken" / "metrics.csv").write_text("t\n")
    line = assert_refused(invoke(["view", str(tmp_path / "broken")]), ["view"])
    assert "trajectory.csv" in line


def test_view_writes_the_page_into_the_run_directory_by_default(
    sim_run: Path, tmp_path: Path
) -> None:
    import shutil

    run = tmp_path / "run"
    shutil.copytree(sim_run, run)
    outcome = invoke(["view", str(run)])
    assert outcome.code == 0, outcome
    page = (run / "replay.html").read_text()
    assert "<script src" not in page and "https://" not in page.split("replay-data")[0]
    assert str(run / "replay.html") in outcome.out
