"""Integration: the agent takes its clock from the autopilot's SYSTEM_TIME (the SITL stub sends
it at 1 Hz like PX4, MAVSDK hands it on as unix_epoch_time), reports the offset in its status,
and refuses `swarm on` while it has no time from the autopilot."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    land,
    set_message_interval,
    swarm_on,
    take_off,
    write_mission,
)
from visswarm_fly.agent.clock import CLOCK_NONE
from visswarm_fly.sitl import Fleet

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]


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


def test_swarm_on_is_refused_without_the_autopilots_time(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav):
        set_message_interval(mav, 0, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, -1)  # like no GNSS
        ground = GroundLink(zen, 1)
        try:
            with agents_running([AgentProcess(1, mav, zen, 1, mission, tmp_path)]):
                take_off(ground, 1)  # taking off needs no clock
                s = ground.status(1)
                assert s is not None and s.clock_offset is None and s.clock_spread is None
                status = ground.command(1, "swarm", on=True)
                assert status.ack is not None and not status.ack.accepted
                assert status.ack.reason == CLOCK_NONE and status.state == "hold"
                land(ground, 1)
        finally:
            ground.close()
