"""Integration: heading rate flown with acceleration (direct SET_POSITION_TARGET_LOCAL_NED with
an acceleration + yaw-rate type mask), and a geofence breach -> hold and report."""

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
    swarm_on,
    take_off,
    write_mission,
)
from visswarm_fly.core.frames import wrap_angle
from visswarm_fly.sitl import Fleet, FlightMode

pytestmark = [pytest.mark.integration, pytest.mark.timeout(150)]
HEADING_RATE = 0.3  # rad/s, counter-clockwise (ENU)


def test_heading_rate_is_flown_and_geofence_breach_holds(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    fence = {"min": [-10.0, -10.0, 0.0], "max": [10.0, 10.0, 15.0]}
    mission = write_mission(tmp_path / "m.yaml", 1, flight={"geofence": fence},
                            observation={"heading_rate": HEADING_RATE})
    with Fleet(count=1, base_port=mav) as fleet:
        ground = GroundLink(zen, 1)
        try:
            with agents_running([AgentProcess(1, mav, zen, 1, mission, tmp_path)]):
                take_off(ground, 1)
                swarm_on(ground, 1)
                vehicle = fleet.vehicles[0]
                yaw0, t0 = vehicle.state.yaw, time.monotonic()
                time.sleep(2.0)
                yaw1, t1 = vehicle.state.yaw, time.monotonic()
                rate = wrap_angle(yaw1 - yaw0) / (t1 - t0)
                assert rate == pytest.approx(-HEADING_RATE, abs=0.06)  # NED yaw is clockwise

                # A target beyond the fence is refused; a direction goal flies there.
                refused = ground.command(1, "target", position=(0.0, 30.0, 6.0))
                assert refused.ack is not None and not refused.ack.accepted
                assert "outside the geofence" in refused.ack.reason
                ground.command(1, "direction", direction=(0.0, 1.0, 0.0))  # north, at the fence
                s = ground.wait_for(1, lambda s: s.state == "hold", 30.0, "geofence hold")
                assert "outside geofence" in s.last_error
                ground.wait_for(1, lambda s: s.flight_mode == "HOLD", 5.0, "autopilot hold")
                time.sleep(2.0)
                y = enu_of(vehicle.state.position, 0)[1]
                assert 9.0 < y < 14.0  # held at the fence
                assert vehicle.state.mode is FlightMode.LOITER
                assert math.hypot(*vehicle.state.velocity) < 0.5
        finally:
            ground.close()
