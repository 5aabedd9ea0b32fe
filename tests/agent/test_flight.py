"""Integration: real agent processes, real MAVSDK 4, the real SITL stub, real Zenoh on loopback."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    agents_running,
    enu_of,
    free_block,
    land,
    set_message_interval,
    set_mode,
    swarm_on,
    take_off,
    write_mission,
)
from visswarm_fly.sitl import Fleet, FlightMode

pytestmark = [pytest.mark.integration, pytest.mark.timeout(150)]
GLOBAL_POSITION_INT = 33
PX4_AUTO, PX4_AUTO_LOITER = 4, 3  # PX4 custom main mode AUTO, sub mode LOITER (Hold)


def test_one_agent_goto_swarm_target_stale_position_hold_land(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1, flight={"pose_timeout": 0.5})
    with Fleet(count=1, base_port=mav) as fleet:
        ground = GroundLink(zen, 1)
        try:
            with agents_running([AgentProcess(1, mav, zen, 1, mission, tmp_path)]):
                take_off(ground, 1)
                status = ground.command(1, "goto", position=(0.0, 3.0, 6.0))
                assert status.ack is not None and status.ack.accepted
                ground.wait_for(1, lambda s: s.state == "goto" and s.position is not None
                                and math.dist(s.position, (0.0, 3.0, 6.0)) < 0.5, 20.0, "goto")
                s = swarm_on(ground, 1)
                assert s.target is not None and s.position is not None
                assert math.dist(s.target, s.position) < 1.0  # target here: its own position
                status = ground.command(1, "target", position=(0.0, 8.0, 6.0))
                assert status.ack is not None and status.ack.accepted
                ground.wait_for(1, lambda s: s.position is not None
                                and math.dist(s.position, (0.0, 8.0, 6.0)) < 1.5, 30.0, "target")
                p = enu_of(fleet.vehicles[0].state.position, 0)
                assert math.dist(p, (0.0, 8.0, 6.0)) < 2.0  # the vehicle agrees with the status

                # A pilot takes the vehicle out of offboard: failsafe, the agent stops
                # commanding and does not take it back; only a command re-enters.
                set_mode(mav, 0, PX4_AUTO, PX4_AUTO_LOITER)
                s = ground.wait_for(1, lambda s: s.state == "failsafe", 5.0, "failsafe")
                assert "offboard lost" in s.last_error
                time.sleep(1.0)
                assert fleet.vehicles[0].state.mode is FlightMode.LOITER
                swarm_on(ground, 1)

                refused = ground.command(1, "takeoff", altitude=5.0)
                assert refused.ack is not None and not refused.ack.accepted
                assert "idle" in refused.ack.reason

                # Own position goes stale (the autopilot stops GLOBAL_POSITION_INT): hold.
                set_message_interval(mav, 0, GLOBAL_POSITION_INT, -1)
                s = ground.wait_for(1, lambda s: s.state == "hold", 5.0, "hold on stale position")
                assert "own position" in s.last_error
                ground.wait_for(1, lambda s: s.flight_mode in ("HOLD", "POSCTL"), 5.0, "hold mode")
                set_message_interval(mav, 0, GLOBAL_POSITION_INT, 0)
                land(ground, 1)
                assert fleet.vehicles[0].state.position[2] > -0.3
        finally:
            ground.close()
