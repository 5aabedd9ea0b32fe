"""Integration: the thesis's late target. Two agents swarming; agent 2's copy of a target
change reaches it 2 s after agent 1's (a delayed link). Stamped with an execution time both
copies precede, both agents change target in the same instant; a copy that arrives after its
time is carried out at once and counted late (status `late_commands`)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    land,
    log_events,
    swarm_on,
    take_off,
    write_mission,
)
from visswarm_fly.sitl import Fleet

pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]


def _applied(log_dir: Path, agent_id: int, seq: int) -> float:
    """Host time (unix s) the agent decided on command `seq` (its `command` log event)."""
    events = [e for e in log_events(log_dir, agent_id, "command") if e.get("seq") == seq]
    assert len(events) == 1 and events[0]["accepted"], events
    return float(events[0]["t"])


def test_a_late_copy_of_a_timed_target_changes_in_the_same_instant(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 2, flight={"peer_timeout": 0.5})
    with Fleet(count=2, base_port=mav):
        ground = GroundLink(zen, 2)
        try:
            agents = [AgentProcess(k, mav, zen, 2, mission, tmp_path) for k in (1, 2)]
            with agents_running(agents):
                for k in (1, 2):
                    take_off(ground, k)
                for k in (1, 2):
                    swarm_on(ground, k)
                at = time.time() + 3.0
                first = ground.send(1, "target", position=(3.0, 8.0, 6.0), at=at)
                time.sleep(2.0)  # agent 2's copy, 2 s late: still before its time
                second = ground.send(2, "target", position=(3.0, 8.0, 6.0), at=at)
                for k, seq in ((1, first), (2, second)):
                    ground.wait_for(k, lambda s, q=seq: s.ack is not None and s.ack.seq == q,
                                    15.0, "the timed target's ack")  # fmt: skip
                one, two = _applied(tmp_path, 1, first), _applied(tmp_path, 2, second)
                # Both at their time (ticks at 30 Hz; generous for a loaded machine), not 2 s apart.
                assert at - 0.05 <= one < at + 0.6 and at - 0.05 <= two < at + 0.6, (at, one, two)
                assert abs(one - two) < 0.6, (one, two)
                s = ground.status(2)
                assert s is not None and not s.late_commands

                # A copy after its time: carried out at once, counted late.
                late = ground.send(2, "target", position=(3.0, 6.0, 6.0), at=time.time() - 1.0)
                s = ground.wait_for(2, lambda s: s.ack is not None and s.ack.seq == late, 10.0,
                                    "the late target's ack")  # fmt: skip
                assert s.ack is not None and s.ack.accepted
                s = ground.wait_for(2, lambda s: s.late_commands == 1, 5.0, "late_commands 1")
                assert s.command_delay is not None and s.command_delay < 5.0
                for k in (1, 2):
                    land(ground, k)
        finally:
            ground.close()
