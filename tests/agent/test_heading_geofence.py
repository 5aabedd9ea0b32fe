"""Heading rate flown with acceleration (direct SET_POSITION_TARGET_LOCAL_NED with an
acceleration + yaw-rate type mask: real-time, real processes and MAVSDK), and a geofence
breach -> hold and report (virtual time, the shipped code: tests/rehearsal/swarm.py)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    swarm_on,
    take_off,
    write_mission,
)
from tests.rehearsal.swarm import VirtualSwarm
from visswarm_fly.agent.options import AgentOptions
from visswarm_fly.core.frames import wrap_angle
from visswarm_fly.rehearsal.model_vehicle import PHYSICS_HZ, TELEMETRY_HZ
from visswarm_fly.sitl import Fleet, FlightMode

HEADING_RATE = 0.3  # rad/s, counter-clockwise (ENU)
FENCE = {"min": [-10.0, -10.0, 0.0], "max": [10.0, 10.0, 15.0]}
STATUS_PERIOD = 1.0 / AgentOptions.status_hz  # 0.5 s
TICK = 1.0 / AgentOptions.control_hz


# The yaw rate goes out in the direct setpoint's type mask (MAVSDK's MAVLink-direct plugin),
# which the rehearsal's vehicle model does not carry: this one needs the real agent process,
# MAVSDK and the SITL stub.
@pytest.mark.integration
@pytest.mark.timeout(150)
def test_heading_rate_is_flown_with_acceleration(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1, flight={"geofence": FENCE},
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
        finally:
            ground.close()


@pytest.mark.timeout(120)
def test_geofence_breach_holds(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1, flight={"geofence": FENCE})
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        ground = swarm.ground
        take_off(ground, 1)
        swarm_on(ground, 1)
        # A target beyond the fence is refused; a direction goal flies there.
        refused = ground.command(1, "target", position=(0.0, 30.0, 6.0))
        assert refused.ack is not None and not refused.ack.accepted
        assert "outside the geofence" in refused.ack.reason
        ground.command(1, "direction", direction=(0.0, 1.0, 0.0))  # north, at the fence
        swarm.run_until(lambda: swarm.position_enu(1)[1] > FENCE["max"][1], 30.0, "at the fence")
        # the autopilot holds within a telemetry sample, a control tick and a physics step
        swarm.run_until(lambda: swarm.model(1).mode is FlightMode.LOITER,
                        1.0 / TELEMETRY_HZ + TICK + 1.0 / PHYSICS_HZ, "autopilot hold")
        s = ground.wait_for(1, lambda s: s.state == "hold", STATUS_PERIOD + TICK,
                            "geofence hold")
        assert "outside geofence" in s.last_error
        ground.wait_for(1, lambda s: s.flight_mode == "HOLD", STATUS_PERIOD + TICK,
                        "autopilot hold reported")
        swarm.run_for(2.0)
        y = swarm.position_enu(1)[1]
        assert 9.0 < y < 14.0  # held at the fence
        assert swarm.model(1).mode is FlightMode.LOITER
        assert math.hypot(*swarm.model(1).body.velocity) < 0.5
