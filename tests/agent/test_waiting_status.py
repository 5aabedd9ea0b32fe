"""An agent waiting for its mission publishes its status at 2 Hz whatever it hears (the
ground's heartbeats at 2 Hz do not double it), and answers a command it refuses at once;
on virtual time with the shipped code (tests/rehearsal/swarm.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.agent.harness import write_mission
from tests.rehearsal.swarm import VirtualSwarm

pytestmark = pytest.mark.timeout(120)


def test_the_waiting_status_is_2_hz_and_a_refusal_is_answered_at_once(tmp_path: Path) -> None:
    placed = write_mission(tmp_path / "m.yaml", 1)  # where the vehicle's home is, no more
    with VirtualSwarm(None, 1, tmp_path, origin_of=placed) as swarm:
        ground = swarm.ground
        ground.wait_for(1, lambda s: s.state == "idle", 5.0, "the first status")
        before = len(ground.history[1])
        swarm.run_for(10.0)  # the ground's heartbeat goes on at 2 Hz meanwhile
        assert 19 <= len(ground.history[1]) - before <= 21, len(ground.history[1]) - before
        sent = swarm.world.now
        refused = ground.command(1, "takeoff", altitude=5.0)
        assert refused.ack is not None and not refused.ack.accepted, refused.ack
        assert swarm.world.now - sent < 0.1  # not at the next 2 Hz status
