"""The agent takes its clock from the autopilot's SYSTEM_TIME (the SITL stub sends it at 1 Hz
like PX4, MAVSDK hands it on as unix_epoch_time), reports the offset in its status, and
refuses `swarm on` while it has no time from the autopilot.

The measured offset runs real processes (the stub's SYSTEM_TIME through MAVLink and MAVSDK:
only they show it); the refusal runs on virtual time, the shipped code
(tests/rehearsal/swarm.py), with the vehicle model sending no SYSTEM_TIME."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    land,
    swarm_on,
    take_off,
    write_mission,
)
from tests.rehearsal.swarm import VirtualSwarm
from visswarm_fly.agent.clock import CLOCK_NONE
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rehearsal.model_vehicle import FleetModel, ModelVehicle
from visswarm_fly.sitl import Fleet

pytestmark = pytest.mark.timeout(120)


@pytest.mark.integration
def test_the_offset_is_measured_and_reported(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav):
        ground = GroundLink(zen, 1)
        try:
            with agents_running([AgentProcess(1, mav, zen, 1, mission, tmp_path)]):
                s = ground.wait_for(1, lambda s: s.clock_offset is not None, 40.0, "clock offset")
                # Stub and agent share this host's clock: the offset is the message's way
                # here (negative, small); generous for a loaded machine.
                assert s.clock_offset is not None and -1.0 < s.clock_offset <= 0.01
                assert s.clock_spread is not None and 0.0 <= s.clock_spread < 0.25
                take_off(ground, 1)
                swarm_on(ground, 1)
                land(ground, 1)
        finally:
            ground.close()


def _without_system_time(swarm: VirtualSwarm) -> None:
    """The vehicles' autopilots send no SYSTEM_TIME (the stub's stream switched off with
    SET_MESSAGE_INTERVAL -1, like an autopilot without GNSS time): every other stream flows."""
    fleet = swarm.fleet

    def vehicle(sysid: int, mission: Mission) -> ModelVehicle:
        link = FleetModel.vehicle(fleet, sysid, mission)
        link._system_time = lambda: None  # type: ignore[method-assign]  # before connect()
        return link

    fleet.vehicle = vehicle  # type: ignore[method-assign]


def test_swarm_on_is_refused_without_the_autopilots_time(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1)
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        _without_system_time(swarm)  # before the agent connects (the world has not run)
        ground = swarm.ground
        take_off(ground, 1)  # taking off needs no clock
        s = ground.status(1)
        assert s is not None and s.clock_offset is None and s.clock_spread is None
        status = ground.command(1, "swarm", on=True)
        assert status.ack is not None and not status.ack.accepted
        assert status.ack.reason == CLOCK_NONE and status.state == "hold"
        assert swarm.model(1).mode.name == "LOITER"  # nothing changed: the autopilot holds
        land(ground, 1)
        swarm.run_until(lambda: swarm.model(1).on_ground and not swarm.model(1).armed, 5.0,
                        "down and disarmed")
