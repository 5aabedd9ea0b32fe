"""One agent's whole flight on virtual time with the shipped code (tests/rehearsal/swarm.py):
go-to, swarm on and a target, a pilot taking the vehicle out of offboard, a refused
takeoff, own position going stale, land."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from tests.agent.harness import land, swarm_on, take_off, write_mission
from tests.rehearsal.swarm import VirtualSwarm
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.decisions.setpoint_authority import StreamHolder
from visswarm_fly.rehearsal.model_vehicle import ModelVehicle
from visswarm_fly.sitl.flight import ACCEPTED
from visswarm_fly.sitl.modes import FlightMode, flight_mode_from_request

pytestmark = pytest.mark.timeout(120)
PX4_AUTO, PX4_AUTO_LOITER = 4, 3  # PX4 custom main mode AUTO, sub mode LOITER (Hold)
POSE_TIMEOUT = 0.5  # s: the mission's flight.pose_timeout (the shipped value)
TICK = 1 / 30  # s: the control loop's period
STATUS = 0.5  # s: the status's period (2 Hz)
TELEMETRY = 1 / 30  # s: GLOBAL_POSITION_INT's period as the agent asks for it
# What GLOBAL_POSITION_INT carries into the agent's snapshot
# (agent.telemetry.VehicleTelemetry._on_position).
GLOBAL_POSITION_FIELDS = ("position_stamp", "position", "lat", "lon", "alt", "relative_alt",
                          "velocity_stamp", "velocity", "velocity_ned", "heading")


class GlobalPositionStopped:
    """The autopilot stops sending GLOBAL_POSITION_INT (a ground tool's SET_MESSAGE_INTERVAL
    -1) until `restart()` (interval 0: its default rate again). The rest of its telemetry
    flows on (heartbeat, mode, armed, in air, LOCAL_POSITION_NED): the agent's snapshot
    keeps that message's last fields and no new-position callback comes."""

    def __init__(self, vehicle: ModelVehicle) -> None:
        self.vehicle = vehicle
        self.last = vehicle.snapshot()
        self.live = vehicle.snapshot
        self.on_position = vehicle.on_position
        vehicle.on_position = None
        vehicle.snapshot = self._snapshot  # type: ignore[method-assign]

    def _snapshot(self) -> VehicleSnapshot:
        last = {name: getattr(self.last, name) for name in GLOBAL_POSITION_FIELDS}
        return dataclasses.replace(self.live(), **last)

    def restart(self) -> None:
        del self.vehicle.snapshot  # the class's own again
        self.vehicle.on_position = self.on_position


def _pilot_set_mode(swarm: VirtualSwarm, agent_id: int, main_mode: int, sub_mode: int) -> None:
    """A pilot's ground tool switches vehicle `agent_id` to a PX4 custom mode (DO_SET_MODE,
    as the SITL stub carries it out: `sitl.commands`)."""
    mode = flight_mode_from_request(main_mode, sub_mode)
    assert mode is not None
    home_alt = swarm.fleet.homes[agent_id].alt
    assert swarm.model(agent_id).set_mode(mode, swarm.world.now, home_alt) == ACCEPTED


def test_one_agent_goto_swarm_target_stale_position_hold_land(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1, flight={"pose_timeout": POSE_TIMEOUT})
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        ground = swarm.ground
        take_off(ground, 1)
        vehicle = swarm.agents[1].vehicle  # the agent's autopilot link
        assert vehicle is not None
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
        p = swarm.position_enu(1)  # the vehicle model's own position
        assert math.dist(p, (0.0, 8.0, 6.0)) < 2.0  # the vehicle agrees with the status

        # A pilot takes the vehicle out of offboard: failsafe, the agent stops
        # commanding and does not take it back; only a command re-enters.
        _pilot_set_mode(swarm, 1, PX4_AUTO, PX4_AUTO_LOITER)
        s = ground.wait_for(1, lambda s: s.state == "failsafe", TELEMETRY + TICK + STATUS,
                            "failsafe")
        assert "offboard lost" in s.last_error
        swarm.run_for(1.0)
        assert swarm.model(1).mode is FlightMode.LOITER
        assert vehicle.authority.holder is StreamHolder.NOBODY  # it sends no setpoints
        last = ground.status(1)
        assert last is not None and last.state == "failsafe"  # it did not take it back
        swarm_on(ground, 1)

        refused = ground.command(1, "takeoff", altitude=5.0)
        assert refused.ack is not None and not refused.ack.accepted
        assert "idle" in refused.ack.reason

        # Own position goes stale (the autopilot stops GLOBAL_POSITION_INT): hold within
        # pose_timeout, a tick and a status.
        stopped = GlobalPositionStopped(vehicle)
        s = ground.wait_for(1, lambda s: s.state == "hold", POSE_TIMEOUT + TICK + STATUS,
                            "hold on stale position")
        assert "own position" in s.last_error
        ground.wait_for(1, lambda s: s.flight_mode in ("HOLD", "POSCTL"), TICK + STATUS,
                        "hold mode")
        assert swarm.model(1).mode in (FlightMode.LOITER, FlightMode.POSCTL)
        stopped.restart()
        land(ground, 1)
        assert swarm.model(1).body.position[2] > -0.3
