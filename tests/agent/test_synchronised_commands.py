"""The thesis's late target, on virtual time with the shipped code (tests/rehearsal/swarm.py).
Two agents swarming; agent 2's copy of a target change reaches it 2 s after agent 1's (a
delayed link). Stamped with an execution time both copies precede, both agents change
target in the same instant; a copy that arrives after its time is carried out at once and
counted late (status `late_commands`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.agent.harness import land, log_events, swarm_on, take_off, write_mission
from tests.rehearsal.swarm import VirtualSwarm

pytestmark = pytest.mark.timeout(120)

TICK = 1 / 30  # s: the control loop's period (commands are decided on its ticks)
CLOCK = 1e-3  # s: the synchronised clock's offset to the host's (SYSTEM_TIME's µs, rounded)
STATUS = 0.5  # s: the status's period (2 Hz)


def _applied(log_dir: Path, agent_id: int, seq: int) -> float:
    """Host time (unix s) the agent decided on command `seq` (its `command` log event)."""
    events = [e for e in log_events(log_dir, agent_id, "command") if e.get("seq") == seq]
    assert len(events) == 1 and events[0]["accepted"], events
    return float(events[0]["t"])


def test_a_late_copy_of_a_timed_target_changes_in_the_same_instant(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 2, flight={"peer_timeout": 0.5})
    with VirtualSwarm(mission, 2, tmp_path) as swarm:
        ground = swarm.ground
        for k in (1, 2):
            take_off(ground, k)
        for k in (1, 2):
            swarm_on(ground, k)
        at = swarm.world.clock.time() + 3.0
        first = ground.send(1, "target", position=(3.0, 8.0, 6.0), at=at)
        swarm.run_for(2.0)  # agent 2's copy, 2 s late: still before its time
        second = ground.send(2, "target", position=(3.0, 8.0, 6.0), at=at)
        due = at - swarm.world.clock.time() + TICK + STATUS  # s: decided, then in a status
        for k, seq in ((1, first), (2, second)):
            ground.wait_for(k, lambda s, q=seq: s.ack is not None and s.ack.seq == q, due,
                            "the timed target's ack")
        one, two = _applied(tmp_path, 1, first), _applied(tmp_path, 2, second)
        # Both at their time (the first tick at or after it), not 2 s apart.
        assert at - CLOCK <= one < at + TICK + CLOCK, (at, one)
        assert at - CLOCK <= two < at + TICK + CLOCK, (at, two)
        assert abs(one - two) < TICK + CLOCK, (one, two)
        s = ground.status(2)
        assert s is not None and not s.late_commands

        # A copy after its time: carried out at once, counted late.
        sent = swarm.world.clock.time()
        late = ground.send(2, "target", position=(3.0, 6.0, 6.0), at=sent - 1.0)
        s = ground.wait_for(2, lambda s: s.ack is not None and s.ack.seq == late,
                            TICK + STATUS, "the late target's ack")
        assert s.ack is not None and s.ack.accepted
        assert sent <= _applied(tmp_path, 2, late) < sent + TICK + CLOCK  # on the next tick
        s = ground.wait_for(2, lambda s: s.late_commands == 1, STATUS, "late_commands 1")
        assert s.command_delay is not None and s.command_delay < TICK + CLOCK
        for k in (1, 2):
            land(ground, k)
