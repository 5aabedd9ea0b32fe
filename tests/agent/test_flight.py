"""Integration: real agent processes, real MAVSDK 4, the real SITL stub, real Zenoh on loopback."""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import pytest

from tests.agent.harness import AgentProcess, GroundLink, agents_running, free_block, write_mission
from visswarm_fly.sitl import Fleet

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]


def enu(vehicle_state_position: tuple[float, float, float], index: int) -> tuple[float, float, float]:
    """SITL local NED about vehicle `index`'s home (6 m east per index) -> mission ENU."""
    n, e, d = vehicle_state_position
    return (e + 6.0 * index, n, -d)


def take_off(ground: GroundLink, agent_id: int, altitude: float = 5.0) -> None:
    ground.wait_for(agent_id, lambda s: s.state == "idle", 30.0, "idle status")
    assert ground.command(agent_id, "takeoff", altitude=altitude).ack.accepted  # type: ignore[union-attr]
    ground.wait_for(agent_id, lambda s: s.state == "hold" and s.in_air, 30.0, "airborne hold")


def test_one_agent_takes_off_swarms_to_a_target_and_lands(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav) as fleet:
        ground = GroundLink(zen, 1)
        try:
            with agents_running([AgentProcess(1, mav, zen, 1, mission, tmp_path)]):
                take_off(ground, 1)
                status = ground.command(1, "swarm", on=True)
                assert status.ack and status.ack.accepted
                s = ground.wait_for(1, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD",
                                    10.0, "offboard swarm")
                assert s.target is not None and s.position is not None
                assert math.dist(s.target, s.position) < 1.0  # target := own position at swarm on
                assert ground.command(1, "target", position=(0.0, 8.0, 6.0)).ack.accepted  # type: ignore[union-attr]
                ground.wait_for(1, lambda s: s.position is not None
                                and math.dist(s.position, (0.0, 8.0, 6.0)) < 1.5, 30.0, "target")
                p = enu(fleet.vehicles[0].state.position, 0)
                assert math.dist(p, (0.0, 8.0, 6.0)) < 2.0
                refused = ground.command(1, "takeoff", altitude=5.0)
                assert refused.ack and not refused.ack.accepted and "idle" in refused.ack.reason
                assert ground.command(1, "land").ack.accepted  # type: ignore[union-attr]
                ground.wait_for(1, lambda s: s.state == "idle" and not s.in_air, 40.0, "landed")
                assert fleet.vehicles[0].state.position[2] > -0.3
        finally:
            ground.close()
