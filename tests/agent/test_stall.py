"""Integration: a stalled agent loop (injected blocking pause): the watchdog brakes, holds."""

from __future__ import annotations

import math
import signal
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
from visswarm_fly.sitl import Fleet, FlightMode

pytestmark = [pytest.mark.integration, pytest.mark.timeout(150)]
STALL = 3.0  # s the agent's event loop blocks


def speed(fleet: Fleet) -> float:
    return math.hypot(*fleet.vehicles[0].state.velocity)


@pytest.mark.parametrize(
    "heading_rate",
    [0.0, 0.2],  # MAVSDK Offboard setpoints (re-sent by MAVSDK); direct accel + yaw rate
    ids=["offboard-plugin", "direct-yaw-rate"],
)
def test_stalled_loop_is_braked_then_held_by_the_watchdog(
    tmp_path: Path, heading_rate: float
) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1,
                            flight={"stall_timeout": 0.2, "brake_time": 1.0},
                            observation={"heading_rate": heading_rate})
    with Fleet(count=1, base_port=mav) as fleet:
        ground = GroundLink(zen, 1)
        try:
            agent = AgentProcess(1, mav, zen, 1, mission, tmp_path, hooks=True, stall=STALL)
            with agents_running([agent]):
                take_off(ground, 1)
                swarm_on(ground, 1)
                ground.command(1, "target", position=(0.0, 40.0, 6.0))
                end = time.monotonic() + 20.0
                while speed(fleet) < 1.5:
                    assert time.monotonic() < end, "never got going"
                    time.sleep(0.05)
                before = speed(fleet)
                agent.signal(signal.SIGUSR1)  # the loop blocks for STALL s
                stalled = time.monotonic()
                time.sleep(1.0)  # stall_timeout 0.2 + most of the 1.0 s of braking
                assert speed(fleet) < 0.5 * before  # braking, not re-sent acceleration
                while fleet.vehicles[0].state.mode is FlightMode.OFFBOARD:
                    assert time.monotonic() - stalled < 2.0, "watchdog never held"
                    time.sleep(0.05)
                held = time.monotonic() - stalled
                assert 1.0 < held < STALL  # hold after the braking, while still stalled
                assert fleet.vehicles[0].state.mode in (FlightMode.LOITER, FlightMode.POSCTL)
                s = ground.wait_for(1, lambda s: s.state == "hold", STALL + 3.0, "hold status")
                assert "watchdog" in s.last_error
                time.sleep(1.0)  # the resumed loop must not take the vehicle back
                assert fleet.vehicles[0].state.mode is not FlightMode.OFFBOARD
                assert speed(fleet) < 0.5
        finally:
            ground.close()
