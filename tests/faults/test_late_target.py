"""The thesis's late target, flown: the link between the ground station and agent 3 alone
passes a `TcpRelay` that holds every chunk 2 s (both ways) from the swarm on to the end, so
agent 3 gets every command 2 s after agents 1 and 2 and its answers come back 2 s late.

In the thesis's flight the late agent kept its old target for those 2 s while the others
flew to the new one. Here the ground station stamps each step's commands with an execution
time, its lead grown from the delay agent 3 reports (status `command_delay`: twice it
plus 0.1 s), so all three change target in the same instant: each agent's `command` log
event for both targets lies within a few ticks of the others', none counted late, and the
slow answers are waited for, not retried.
"""

from __future__ import annotations

from typing import Any

import pytest

from tests.agent.harness import log_events
from tests.faults.flight import SPACING, FaultFlight, FlightPlan, fault_mission
from tests.faults.runner import FaultCase, FaultResult, FlightPool

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]

AGENTS = 3
LATE = 3  # the agent whose link with the ground station is slow
DELAY = 2.0  # s, each way
SAME_INSTANT = 0.6  # s: both targets applied by all three within this (30 Hz ticks, loaded)


def late_target_mission(name: str) -> dict[str, Any]:
    mission = fault_mission(AGENTS, name, ground_hold_after=8.0, ground_land_after=15.0)
    mid = SPACING * (AGENTS - 1) / 2
    # No hold step: the agents follow each other until the first target (a hold at swarm on
    # would be one more command through the 2 s link, late and retried, beside the test).
    mission["steps"] = [
        {"at": 12.0, "name": "north", "target": {"agents": "all", "position": [mid, 12.0, 5.0]}},
        {"at": 32.0, "name": "back", "target": {"agents": "all", "position": [mid, 0.0, 5.0]}},
        {"until": {"com_within": 2.0, "speed_below": 0.5, "timeout": 25.0},
         "name": "land", "land": {"agents": "all"}},
    ]  # fmt: skip
    return mission


def _delay_ground_link(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    assert flight.zenoh_relay is not None and flight.observer is not None
    flight.zenoh_relay.impair(delay=DELAY)
    flight.wait_ground("landing: done", 150.0)
    applied: dict[int, list[float]] = {}
    for k in range(1, AGENTS + 1):
        events = log_events(flight.logs / f"agent-{k}", k, "command")
        applied[k] = [float(e["t"]) for e in events if e.get("kind") == "target" and e["accepted"]]
    delays: dict[int, float] = {}
    late: dict[int, int] = {}
    for k in range(1, AGENTS + 1):
        seen = [s.status for s in flight.observer.since(k, swarm_on + 2 * DELAY + 2.0)]
        delays[k] = max((s.command_delay for s in seen if s.command_delay is not None),
                        default=float("nan"))  # fmt: skip
        late[k] = max((s.late_commands or 0 for s in seen), default=0)
    return {"applied": applied, "command_delay": delays, "late": late}


NAME = "late-target-2s"
PLAN = FlightPlan(NAME, agents=AGENTS, ground_relay=LATE, mission=late_target_mission(NAME))
LATE_TARGET = FaultCase(PLAN, _delay_ground_link)


@pytest.mark.fault_case(LATE_TARGET)
def test_a_2_s_late_link_to_one_agent_and_every_target_still_changes_in_the_same_instant(
    fault_flights: FlightPool,
) -> None:
    result: FaultResult = fault_flights.result(LATE_TARGET)
    seen = result.seen
    summary = result.report.summary
    assert summary is not None and summary["outcome"] == "completed", summary
    assert [s["name"] for s in summary["steps_fired"]] == ["north", "back", "land"]
    # The premise: agent 3's commands really came 2 s late, the others' at once.
    delays = seen["command_delay"]
    assert delays[LATE] > DELAY - 0.3, seen
    assert all(delays[k] < 0.5 for k in range(1, AGENTS + 1) if k != LATE), seen
    # Both targets, all three agents, one instant.
    applied = seen["applied"]
    assert all(len(applied[k]) == 2 for k in applied), seen
    for step in (0, 1):
        times = [applied[k][step] for k in applied]
        assert max(times) - min(times) < SAME_INSTANT, (step, times)
    assert seen["late"] == {k: 0 for k in range(1, AGENTS + 1)}, seen
    assert summary["command_retries"] == 0 and summary["never_acknowledged"] == [], summary
    result.report.assert_safe()  # no pair below 3 m, every exit 0, all down and disarmed
