"""A peer on the ground is heard but not drawn. (Virtual time, the shipped
code: tests/rehearsal/swarm.py.)

Agent 2 sits on the ground publishing its pose (state `idle`); agent 1 flies as a follower
(no target): with agent 2 drawn, the visual attraction would pull it down and sideways
toward the landed peer; as in the simulator, a peer on the ground, climbing or landing is
not drawn, so agent 1 stays where it is.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.agent.harness import land, swarm_on, take_off, write_mission
from tests.rehearsal.swarm import VirtualSwarm

pytestmark = pytest.mark.timeout(120)


def test_a_landed_peer_does_not_pull_the_swarm_down(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 2)
    with VirtualSwarm(mission, 2, tmp_path) as swarm:
        ground = swarm.ground
        ground.wait_for(2, lambda s: s.state == "idle", 30.0, "agent 2 idle")
        take_off(ground, 1)
        swarm_on(ground, 1)
        status = ground.command(1, "release")  # a follower: only what it sees moves it
        assert status.ack is not None and status.ack.accepted
        ground.wait_for(1, lambda s: 2 in s.neighbours, 5.0, "agent 2 heard")
        start = swarm.position_enu(1)
        swarm.run_for(10.0)
        s = ground.status(1)
        assert s is not None and s.state == "swarm" and 2 in s.neighbours  # heard
        end = swarm.position_enu(1)
        assert abs(end[2] - start[2]) < 0.6, (start, end)  # unfixed: > 1.4 m down
        assert math.dist(start, end) < 1.0, (start, end)
        assert ground.status(2).state == "idle"  # type: ignore[union-attr]
        assert swarm.model(2).on_ground and not swarm.model(2).armed
        land(ground, 1)
