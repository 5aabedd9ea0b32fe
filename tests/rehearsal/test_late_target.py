"""The thesis's late target, rehearsed: the link between the ground station and agent 3 alone
holds everything 2 s (both ways, in order) from the swarm on to the end, so agent 3 gets
every command 2 s after agents 1 and 2 and its answers come back 2 s late.

In the thesis's flight the late agent kept its old target for those 2 s while the others
flew to the new one. Here the ground station stamps each step's commands with an execution
time, its lead grown from the delay agent 3 reports (status `command_delay`: twice it plus
0.1 s), so all three change target in the same instant: each agent's `command` log event
for both targets lies within a tick of the others', none counted late, and the slow
answers are waited for, not retried.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.agent.harness import log_events
from tests.rehearsal.flight import SPACING, RehearsedFlight, fault_mission
from visswarm_fly.rehearsal.bus import LinkModel
from visswarm_fly.rehearsal.operator import Action
from visswarm_fly.rehearsal.runner import Rehearsal

pytestmark = pytest.mark.timeout(300)

AGENTS = 3
LATE = 3  # the agent whose link with the ground station is slow
DELAY = 2.0  # s, each way
SAME_INSTANT = 0.05  # s: both targets applied by all three within this (30 Hz ticks)


def late_target_mission(name: str) -> dict[str, Any]:
    mission = fault_mission(AGENTS, name)
    mid = SPACING * (AGENTS - 1) / 2
    # No hold step: the agents follow each other until the first target (a hold at swarm on
    # would be one more command through the 2 s link, before the lead has grown).
    mission["steps"] = [
        {"at": 12.0, "name": "north", "target": {"agents": "all", "position": [mid, 12.0, 5.0]}},
        {"at": 32.0, "name": "back", "target": {"agents": "all", "position": [mid, 0.0, 5.0]}},
        {"until": {"com_within": 2.0, "speed_below": 0.5, "timeout": 25.0},
         "name": "land", "land": {"agents": "all"}},
    ]
    return mission


async def _slow_ground_link(rehearsal: Rehearsal) -> None:
    bus, slow = rehearsal.bus, LinkModel(DELAY, ordered=True)
    bus.links[("ground", f"agent-{LATE}")] = bus.links[(f"agent-{LATE}", "ground")] = slow


def test_a_2_s_late_link_to_one_agent_and_every_target_still_changes_in_the_same_instant(
    tmp_path: Path,
) -> None:
    flight = RehearsedFlight(tmp_path / "run", late_target_mission("late-target-2s"),
                             actions=(Action(0.0, _slow_ground_link, "slow link"),))
    summary = flight.run()
    assert summary["outcome"] == "completed", summary["outcome"]
    assert [s["name"] for s in summary["steps_fired"]] == ["north", "back", "land"]
    # The premise: agent 3's commands really came 2 s late, the others' at once.
    delays, late = {}, {}
    for k in range(1, AGENTS + 1):
        seen = [s.status for s in flight.observer.since(k, flight.t0 + 2 * DELAY + 2.0)]
        delays[k] = max(s.command_delay for s in seen if s.command_delay is not None)
        late[k] = max(s.late_commands or 0 for s in seen)
    assert delays[LATE] > DELAY - 0.1, delays
    assert all(delays[k] < 0.5 for k in range(1, AGENTS + 1) if k != LATE), delays
    # Both targets, all three agents, one instant.
    applied = {k: [float(e["t"]) for e in log_events(tmp_path / "run" / "agents", k, "command")
                   if e.get("kind") == "target" and e["accepted"]]
               for k in range(1, AGENTS + 1)}
    assert all(len(times) == 2 for times in applied.values()), applied
    for step in (0, 1):
        times = [applied[k][step] for k in applied]
        assert max(times) - min(times) < SAME_INSTANT, (step, times)
    assert late == {k: 0 for k in range(1, AGENTS + 1)}, late
    assert summary["command_retries"] == 0 and summary["never_acknowledged"] == [], summary
    flight.assert_safe()
