"""A frozen agent process (SIGSTOP, then SIGCONT) is taken back with `resume` (virtual
time, the shipped code: tests/rehearsal/swarm.py).

The agent side: while the process is frozen the autopilot's offboard-loss
failsafe holds the vehicle; after SIGCONT the agent sits in failsafe/hold with its reason
and does not take the vehicle back by itself. `resume` re-enters the swarm from there,
keeping the agent's target, and is refused with a reason when unsafe (here: on the
ground, and own position stale).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.agent.harness import land, log_events, swarm_on, take_off, write_mission
from tests.rehearsal.swarm import VirtualSwarm
from visswarm_fly.mission.schema import FlightConfig, Mission
from visswarm_fly.rehearsal.model_vehicle import (
    PHYSICS_HZ,
    TELEMETRY_HZ,
    FleetModel,
    ModelVehicle,
)
from visswarm_fly.sitl import FlightMode
from visswarm_fly.sitl.params import ParameterTable

pytestmark = pytest.mark.timeout(120)
TARGET = (0.0, 6.0, 6.0)
FROZEN = 3.0  # s the process stays stopped once the autopilot has taken over
TICK = 1 / 30  # s, the control loop's period at its default rate
STATUS = 0.5  # s, the status period (2 Hz)
COM_OF_LOSS_T = float(ParameterTable()["COM_OF_LOSS_T"])  # the stub's shipped value
POSE_TIMEOUT = FlightConfig().pose_timeout
# What GLOBAL_POSITION_INT carries into the snapshot (agent/vehicle.py `_on_position`).
POSITION_FIELDS = ("position_stamp", "position", "lat", "lon", "alt", "relative_alt",
                   "velocity_stamp", "velocity", "velocity_ned", "heading")


class PositionStream:
    """Vehicle 1's GLOBAL_POSITION_INT, to be switched off (`on = False`) as the real test
    does with SET_MESSAGE_INTERVAL -1: the position (and its velocity, heading) stays
    what it was while every other stream goes on (the link stays alive); the fresh local
    NED pairs with the last position, as agent/vehicle.py's `_on_local_ned` pairs them."""

    def __init__(self, swarm: VirtualSwarm) -> None:
        self.on = True
        fleet = swarm.fleet

        def vehicle(sysid: int, mission: Mission) -> ModelVehicle:
            link = FleetModel.vehicle(fleet, sysid, mission)
            link._telemetry = self._wrap(link)  # type: ignore[method-assign]  # before connect
            return link

        fleet.vehicle = vehicle  # type: ignore[method-assign]

    def _wrap(self, link: ModelVehicle) -> Callable[[], None]:
        telemetry = link._telemetry

        def without_position() -> None:
            if self.on:
                telemetry()
                return
            before, hook = link._state, link.on_position
            link.on_position = None  # no position callback: no GLOBAL_POSITION_INT came
            try:
                telemetry()
            finally:
                link.on_position = hook
            if link._state is not before:  # something came (the link is up)
                kept = {name: getattr(before, name) for name in POSITION_FIELDS}
                link._state = dataclasses.replace(link._state, local_enu=before.position,
                                                  **kept)

        return without_position


def test_frozen_agent_sits_in_failsafe_until_resumed(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1)
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        positions = PositionStream(swarm)
        ground, model, world = swarm.ground, swarm.model(1), swarm.world
        ground.wait_for(1, lambda s: s.state == "idle", 30.0, "idle")
        refused = ground.command(1, "resume")
        assert refused.ack is not None and not refused.ack.accepted
        assert refused.ack.reason == "resume only from failsafe or hold, state is idle"

        take_off(ground, 1)
        swarm_on(ground, 1)
        ground.command(1, "target", position=TARGET)
        swarm.run_for(1.0)
        assert model.mode is FlightMode.OFFBOARD

        # SIGSTOP: the whole process stops (its loop, its watchdog, MAVSDK's re-sending).
        node = swarm.agents[1]
        stopped = world.now
        world.freeze(node.loop, COM_OF_LOSS_T + 1.0)
        swarm.bus.stall(node.session.name)
        swarm.run_until(lambda: model.mode is not FlightMode.OFFBOARD, COM_OF_LOSS_T + 1.0,
                        "the offboard-loss failsafe")
        # The last setpoint went out a control tick (or a re-send) before the stop at most.
        lost = world.now - stopped
        assert COM_OF_LOSS_T - TICK < lost <= COM_OF_LOSS_T + 2 / PHYSICS_HZ, lost
        assert model.mode is FlightMode.POSCTL and model.armed and not model.on_ground
        world.freeze(node.loop, FROZEN)  # it stays stopped FROZEN s more
        thawed = node.loop.frozen_until
        swarm.run_for(FROZEN)
        swarm.bus.unstall(node.session.name)  # SIGCONT
        s = ground.wait_for(1, lambda s: s.state in ("failsafe", "hold") and s.reason != "",
                            STATUS + TICK, "failsafe or hold after the freeze")
        assert world.now - thawed <= STATUS + TICK  # its first tick, and a 2 Hz status

        # It stays there: the agent does not take the vehicle back by itself (looked at
        # all along, past the watchdog's braking, brake_time, and its hold).
        def took_back() -> bool:
            last = ground.status(1)
            return model.mode is FlightMode.OFFBOARD or (
                last is not None and last.state not in ("failsafe", "hold"))

        world.run(until=world.now + FlightConfig().brake_time + 2.0, done=took_back)
        assert not took_back(), (model.mode, ground.status(1))
        s = ground.status(1)
        assert s is not None and s.reason != ""

        # Unsafe: own position stale -> refused with the reason, nothing changes.
        positions.on = False
        swarm.run_for(POSE_TIMEOUT + TICK)
        refused = ground.command(1, "resume")
        assert refused.ack is not None and not refused.ack.accepted
        assert refused.ack.reason.startswith("own position stale"), refused.ack
        assert refused.state in ("failsafe", "hold")
        assert model.mode is not FlightMode.OFFBOARD
        positions.on = True
        swarm.run_for(2 / TELEMETRY_HZ)

        accepted = ground.command(1, "resume")
        assert accepted.ack is not None and accepted.ack.accepted, accepted.ack
        s = ground.wait_for(1, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD",
                            10.0, "back in the swarm")
        assert s.target == TARGET and s.reason == ""  # the agent's target was kept
        ground.wait_for(1, lambda s: s.position is not None
                        and math.dist(s.position, TARGET) < 1.5, 30.0, "flies the target")
        land(ground, 1)
        assert node.exit_code is None
        assert swarm.stop(1) == 0
    assert not log_events(tmp_path, 1, "crash")
