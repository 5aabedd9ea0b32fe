"""Integration: a release right after swarm on (a mission's followers at t = 0, before the
agent has entered offboard) keeps the swarm on: the agent swarms as a follower. It used to
fail the queued swarm on ("own position unknown": the target was gone) into failsafe."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    land,
    take_off,
    write_mission,
)
from visswarm_fly.sitl import Fleet

pytestmark = [pytest.mark.integration, pytest.mark.timeout(150)]


def test_release_right_after_swarm_on_swarms_as_a_follower(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav) as fleet:
        assert fleet.vehicles
        ground = GroundLink(zen, 1)
        try:
            with agents_running([AgentProcess(1, mav, zen, 1, mission, tmp_path)]):
                take_off(ground, 1)
                ground.send(1, "swarm", on=True)
                ground.send(1, "release")  # at once: the station's followers step at t = 0
                s = ground.wait_for(1, lambda s: s.state == "swarm" and s.flight_mode
                                    == "OFFBOARD", 10.0, "offboard swarm")  # fmt: skip
                assert s.target is None  # a follower
                s = ground.wait_for(1, lambda s: s.ack is not None and s.ack.kind == "release",
                                    5.0, "release acknowledged")  # fmt: skip
                assert s.ack is not None and s.ack.accepted, s.ack
                assert s.state == "swarm" and not s.last_error, s
                land(ground, 1)
        finally:
            ground.close()
