"""Integration: the ground station falls silent -> the agent holds, then lands."""

from __future__ import annotations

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
from visswarm_fly.sitl import Fleet

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]


def test_silent_ground_station_hold_then_land(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1,
                            flight={"ground_hold_after": 2.0, "ground_land_after": 5.0})
    with Fleet(count=1, base_port=mav) as fleet:
        ground = GroundLink(zen, 1)
        try:
            with agents_running([AgentProcess(1, mav, zen, 1, mission, tmp_path)]):
                take_off(ground, 1)
                swarm_on(ground, 1)
                silent = ground.silence()  # the last heartbeat went out then
                s = ground.wait_for(1, lambda s: s.state == "hold", 5.0, "hold")
                assert 2.0 <= time.monotonic() - silent < 5.0  # after hold_after, before land_after
                assert "ground station silent" in s.last_error
                s = ground.wait_for(1, lambda s: s.state in ("landing", "idle"), 6.0, "landing")
                assert time.monotonic() - silent >= 5.0
                ground.wait_for(1, lambda s: s.state == "idle" and not s.in_air, 40.0, "landed")
                assert fleet.vehicles[0].state.landed
        finally:
            ground.close()
