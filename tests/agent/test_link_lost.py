"""Integration: the autopilot link goes while the agent swarms (issue 8, bug 1).

The autopilot (a real SITL process) is SIGKILLed: the agent must not crash. It enters
failsafe with reason "autopilot link lost", keeps publishing status, refuses commands
while the link is gone, and when the SITL is started again on the same ports it reports
the vehicle's real state (the restarted stub is on the ground: idle) and flies again on
command. Its log's exit code is the real one. The MAVLink traffic is cut for 3 s (a UDP
relay between vehicle and agent): the vehicle's own failsafe holds it in the air, and
when the link is back the agent reports hold in the air and swarms again on command.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    SitlProcess,
    UdpRelay,
    agents_running,
    free_block,
    land,
    log_events,
    swarm_on,
    take_off,
    write_mission,
)
from visswarm_fly.agent.lifecycle import LINK_BACK_AIRBORNE, LINK_BACK_GROUND, LINK_LOST
from visswarm_fly.sitl import Fleet, FlightMode

pytestmark = [pytest.mark.integration, pytest.mark.timeout(240)]


def test_sitl_killed_while_swarming_agent_survives_and_recovers(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    sitl = SitlProcess(1, mav, tmp_path)
    ground = GroundLink(zen, 1)
    try:
        agent = AgentProcess(1, mav, zen, 1, mission, tmp_path)
        with agents_running([agent]):
            take_off(ground, 1)
            swarm_on(ground, 1)
            ground.command(1, "target", position=(3.0, 3.0, 6.0))
            time.sleep(1.0)

            sitl.kill()
            s = ground.wait_for(1, lambda s: s.state == "failsafe" and s.reason == LINK_LOST,
                                15.0, "failsafe: link lost")  # fmt: skip
            # Still alive and still reporting, several status periods later.
            seq = s.seq
            time.sleep(3.0)
            assert agent.proc.poll() is None, agent.stderr()
            s = ground.wait_for(1, lambda s: s.seq >= seq + 4, 5.0, "status goes on")
            assert s.state == "failsafe" and s.reason == LINK_LOST
            refused = ground.command(1, "land")
            assert refused.ack is not None and not refused.ack.accepted
            assert LINK_LOST in refused.ack.reason

            # The autopilot comes back (a fresh stub: on the ground, disarmed).
            sitl = SitlProcess(1, mav, tmp_path, name="sitl-restarted")
            s = ground.wait_for(1, lambda s: s.state == "idle" and s.reason == LINK_BACK_GROUND,
                                30.0, "link back, on the ground")  # fmt: skip
            assert not s.armed and not s.in_air
            # It flies again on command.
            take_off(ground, 1)
            swarm_on(ground, 1)
            land(ground, 1)
            assert agent.proc.poll() is None, agent.stderr()
            agent.signal(signal.SIGTERM)
            assert agent.proc.wait(15.0) == 0
        assert "Traceback" not in agent.stderr()
        assert not log_events(tmp_path, 1, "crash")
        assert [e["exit_code"] for e in log_events(tmp_path, 1, "stop")] == [0]
        assert log_events(tmp_path, 1, "link_lost") and log_events(tmp_path, 1, "link_back")
    finally:
        ground.close()
        sitl.stop()


def test_mavlink_cut_for_3_s_agent_holds_in_the_air_then_swarms_again(tmp_path: Path) -> None:
    mav, vehicle_base, zen = free_block(48), free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    relay = UdpRelay(vehicle_base, mav)  # the vehicle sends to vehicle_base, the agent is on mav
    with Fleet(count=1, base_port=vehicle_base) as fleet:
        ground = GroundLink(zen, 1)
        try:
            agent = AgentProcess(1, mav, zen, 1, mission, tmp_path)
            with agents_running([agent]):
                take_off(ground, 1)
                swarm_on(ground, 1)
                relay.cut()
                cut = time.monotonic()
                ground.wait_for(1, lambda s: s.state == "failsafe" and s.reason == LINK_LOST,
                                10.0, "failsafe: link lost")  # fmt: skip
                end = time.monotonic() + 10.0
                while fleet.vehicles[0].state.mode is FlightMode.OFFBOARD:
                    assert time.monotonic() < end, "no offboard-loss failsafe"
                    time.sleep(0.1)
                time.sleep(max(0.0, cut + 3.0 - time.monotonic()))  # a 3 s cut
                relay.restore()
                s = ground.wait_for(1, lambda s: s.reason == LINK_BACK_AIRBORNE, 15.0,
                                    "link back in the air")  # fmt: skip
                assert s.state == "hold" and s.in_air and s.armed
                assert not fleet.vehicles[0].state.landed
                swarm_on(ground, 1)
                land(ground, 1)
                assert agent.proc.poll() is None, agent.stderr()
            assert not log_events(tmp_path, 1, "crash")
        finally:
            ground.close()
            relay.close()
