"""The flight harnesses tell a paused or starved machine from a flight (tests/machine.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.machine import loop_stalled, machine_paused, machine_slow, machine_starved


def _log(out: Path, entries: list[dict[str, Any]], agent: int = 2) -> Path:
    path = out / "logs" / f"agent-{agent}" / f"agent-{agent}-20261215-134720.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [json.dumps({"agent": agent, "event": "loop", **e}) for e in entries]
    path.write_text("\n".join([*rows, "not json", "[1, 2]"]) + "\n", encoding="utf-8")
    return path


def _clocks(lines: list[tuple[float, float]]) -> list[dict[str, Any]]:
    return [{"t": t, "mono": mono} for t, mono in lines]


def test_a_step_of_the_wall_clock_past_the_monotonic_is_a_pause(tmp_path: Path) -> None:
    # As seen at 13:47 on 2026-12-15: the monotonic clock advanced 5.9 s, the wall clock 33.8 s.
    _log(tmp_path, _clocks([(1000.0, 10.0), (1002.0, 12.0), (1035.8, 17.9), (1037.8, 19.9)]))
    why = machine_paused(tmp_path)
    assert why == "the machine was paused 27.9 s (agent-2-20261215-134720.jsonl)"
    assert machine_starved(tmp_path, None) == why


def test_clocks_that_advance_together_are_no_pause(tmp_path: Path) -> None:
    _log(tmp_path, _clocks([(1000.0, 10.0), (1002.03, 12.0), (1004.0, 14.0), (1004.1, 14.05)]))
    # another agent's log, whose clocks differ from agent 2's: no step within either file
    _log(tmp_path, _clocks([(2000.0, 10.0), (2001.0, 11.0)]), agent=3)
    assert machine_paused(tmp_path) == ""
    assert machine_paused(tmp_path / "absent") == ""
    assert machine_starved(tmp_path) == ""


def test_poses_far_older_than_simulated_are_a_starved_machine(tmp_path: Path) -> None:
    summary = {"t": 1.0, "mono": 1.0, "event": "summary", "age_p99": 0.41}
    _log(tmp_path, [{**summary, "age_p99": 0.13}], agent=4)
    assert machine_slow(tmp_path) == ""
    _log(tmp_path, [summary], agent=4)
    why = "poses 0.41 s old (p99, agent-4-20261215-134720.jsonl) > 0.25 s"
    assert machine_slow(tmp_path) == why
    assert machine_starved(tmp_path) == why
    assert machine_slow(tmp_path, limit=0.6) == ""
    assert machine_starved(tmp_path, None) == ""  # a flight that delays its poses on purpose


def test_a_tripped_watchdog_is_a_stalled_loop(tmp_path: Path) -> None:
    _log(tmp_path, [{"t": 1.0, "mono": 1.0, "event": "transition", "reason": "swarm on"}])
    assert loop_stalled(tmp_path) == ""
    reason = "control loop stalled 1.04 s: watchdog braked and held"
    _log(tmp_path, [{"t": 1.0, "mono": 1.0, "event": "hold", "reason": reason}])
    assert loop_stalled(tmp_path) == f"{reason} (agent-2-20261215-134720.jsonl)"
    assert machine_starved(tmp_path, None) == loop_stalled(tmp_path)


def test_a_fault_flight_the_machine_starved_flies_again_once(tmp_path: Path) -> None:
    from tests.faults.flight import FlightPlan
    from tests.faults.runner import FaultCase, FaultResult, fly

    flown: list[str] = []

    def once(case: FaultCase, out: Path) -> FaultResult:
        flown.append(out.name)
        if out.name == "case":  # the first attempt fails, starved
            raise AssertionError("states include hold")
        return FaultResult(report=None, seen={"out": out.name})  # type: ignore[arg-type]

    def starved(out: Path) -> str:
        return "a loop stalled" if out.name in ("case", "case-again-1") else ""

    case = FaultCase(FlightPlan("case"), lambda flight, t: {}, starved=starved)
    result = fly(case, tmp_path / "case", once)
    assert flown == ["case", "case-again-1"]  # the second, starved too, is the last: kept
    assert result.seen == {"out": "case-again-1"} and result.again == ["a loop stalled"]

    flown.clear()
    with pytest.raises(AssertionError, match="states include hold"):
        fly(FaultCase(FlightPlan("case"), lambda flight, t: {}), tmp_path / "case", once)
    assert flown == ["case"]  # no `starved` check: never again
