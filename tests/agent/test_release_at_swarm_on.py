"""A release right after swarm on (a mission's followers at t = 0, before the agent has
entered offboard) keeps the swarm on: the agent swarms as a follower, rather than failing the queued
swarm on ("own position unknown": the target gone) into failsafe. (Virtual
time, the shipped code: tests/rehearsal/swarm.py.)"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.agent.harness import land, take_off, write_mission
from tests.rehearsal.swarm import VirtualSwarm
from visswarm_fly.sitl import FlightMode

pytestmark = pytest.mark.timeout(120)


def test_release_right_after_swarm_on_swarms_as_a_follower(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1)
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        ground = swarm.ground
        take_off(ground, 1)
        ground.send(1, "swarm", on=True)
        ground.send(1, "release")  # at once: the station's followers step at t = 0
        s = ground.wait_for(1, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD",
                            10.0, "offboard swarm")
        assert s.target is None  # a follower
        s = ground.wait_for(1, lambda s: s.ack is not None and s.ack.kind == "release",
                            5.0, "release acknowledged")
        assert s.ack is not None and s.ack.accepted, s.ack
        assert s.state == "swarm" and not s.last_error, s
        assert swarm.model(1).mode is FlightMode.OFFBOARD
        land(ground, 1)
        swarm.run_until(lambda: swarm.model(1).on_ground and not swarm.model(1).armed, 5.0,
                        "down and disarmed")
