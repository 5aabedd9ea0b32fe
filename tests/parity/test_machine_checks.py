"""The parity harness tells a paused or starved machine from a flight (tests/parity/flights.py)."""

from __future__ import annotations

import json
from pathlib import Path

from tests.parity.flights import machine_paused, machine_slow


def _log(out: Path, lines: list[tuple[float, float]]) -> None:
    path = out / "logs" / "agent-2" / "agent-2-20261215-134720.jsonl"
    path.parent.mkdir(parents=True)
    rows = [json.dumps({"t": t, "mono": mono, "agent": 2, "event": "loop"}) for t, mono in lines]
    path.write_text("\n".join([*rows, "not json"]) + "\n", encoding="utf-8")


def test_a_step_of_the_wall_clock_past_the_monotonic_is_a_pause(tmp_path: Path) -> None:
    # As seen at 13:47 today: the monotonic clock advanced 5.9 s, the wall clock 33.8 s.
    _log(tmp_path, [(1000.0, 10.0), (1002.0, 12.0), (1035.8, 17.9), (1037.8, 19.9)])
    why = machine_paused(tmp_path)
    assert why == "the machine was paused 27.9 s (agent-2-20261215-134720.jsonl)"


def test_clocks_that_advance_together_are_no_pause(tmp_path: Path) -> None:
    _log(tmp_path, [(1000.0, 10.0), (1002.03, 12.0), (1004.0, 14.0), (1004.1, 14.05)])
    assert machine_paused(tmp_path) == ""
    assert machine_paused(tmp_path / "absent") == ""


def test_poses_far_older_than_simulated_are_a_starved_machine(tmp_path: Path) -> None:
    path = tmp_path / "logs" / "agent-4" / "agent-4-20261215-140512.jsonl"
    path.parent.mkdir(parents=True)
    summary = {"t": 1.0, "mono": 1.0, "agent": 4, "event": "summary", "age_p99": 0.41}
    path.write_text(json.dumps({**summary, "age_p99": 0.13}) + "\n", encoding="utf-8")
    assert machine_slow(tmp_path) == ""
    path.write_text(json.dumps(summary) + "\n", encoding="utf-8")
    assert machine_slow(tmp_path) == (
        "poses 0.41 s old (p99, agent-4-20261215-140512.jsonl) > 0.25 s"
    )
