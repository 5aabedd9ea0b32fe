"""The autopilot link goes while the agent swarms.

The one real process fault of the suite: the autopilot (a real SITL process) is
SIGKILLed: the agent must not crash. It enters
failsafe with reason "autopilot link lost", keeps publishing status, refuses commands
while the link is gone, and when the SITL is started again on the same ports it reports
the vehicle's real state (the restarted stub is on the ground: idle) and flies again on
command. Its log's exit code is the real one. Real processes: what MAVSDK does against an
autopilot that really went away and a fresh one on its ports is the subject.

The MAVLink traffic is cut for 3 s (virtual time, the shipped code and the vehicle model:
tests/rehearsal/swarm.py): the vehicle's own failsafe holds it in the air, and when the
link is back the agent reports hold in the air and swarms again on command.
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
    agents_running,
    free_block,
    land,
    log_events,
    swarm_on,
    take_off,
    write_mission,
)
from tests.rehearsal.swarm import VirtualSwarm
from visswarm_fly.decisions.autopilot_link import LINK_SETTLE, LINK_TIMEOUT
from visswarm_fly.decisions.lifecycle import LINK_BACK_AIRBORNE, LINK_BACK_GROUND, LINK_LOST
from visswarm_fly.rehearsal.model_vehicle import PHYSICS_HZ, TELEMETRY_HZ
from visswarm_fly.sitl import FlightMode
from visswarm_fly.sitl.params import ParameterTable

pytestmark = pytest.mark.timeout(120)
TICK = 1 / 30  # s, the control loop's period at its default rate
STATUS = 0.5  # s, the status period (2 Hz)
COM_OF_LOSS_T = float(ParameterTable()["COM_OF_LOSS_T"])  # the stub's shipped value
CUT = 3.0  # s without MAVLink either way


@pytest.mark.integration
@pytest.mark.timeout(240)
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
                                15.0, "failsafe: link lost")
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
                                30.0, "link back, on the ground")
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
    mission = write_mission(tmp_path / "m.yaml", 1)
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        ground, model, world = swarm.ground, swarm.model(1), swarm.world
        take_off(ground, 1)
        swarm_on(ground, 1)
        link = swarm.agents[1].vehicle
        assert link is not None
        link.link_up = False  # the cable cut: nothing either way
        cut = world.now
        # The autopilot's own offboard-loss failsafe: no setpoint reaches it from the cut on.
        swarm.run_until(lambda: model.mode is not FlightMode.OFFBOARD,
                        COM_OF_LOSS_T + 2 / PHYSICS_HZ, "the offboard-loss failsafe")
        assert model.mode is FlightMode.POSCTL and model.armed and not model.on_ground
        ground.wait_for(1, lambda s: s.state == "failsafe" and s.reason == LINK_LOST,
                        cut + LINK_TIMEOUT + STATUS + TICK - world.now, "failsafe: link lost")
        # The last telemetry came up to one period before the cut; then a tick, a status.
        assert LINK_TIMEOUT - 1 / TELEMETRY_HZ < world.now - cut <= LINK_TIMEOUT + STATUS + TICK
        swarm.run_for(cut + CUT - world.now)  # a 3 s cut
        s = ground.status(1)
        assert s is not None and s.state == "failsafe" and s.reason == LINK_LOST, s
        link.link_up = True
        restored = world.now
        s = ground.wait_for(1, lambda s: s.reason == LINK_BACK_AIRBORNE,
                            LINK_SETTLE + 1 / TELEMETRY_HZ + TICK + STATUS,
                            "link back in the air")
        # Back once the telemetry has flowed LINK_SETTLE s without a break; a status.
        assert world.now - restored >= LINK_SETTLE
        assert s.state == "hold" and s.in_air and s.armed
        assert not model.on_ground and model.armed
        swarm_on(ground, 1)
        land(ground, 1)
        assert swarm.agents[1].exit_code is None
        assert swarm.stop(1) == 0
    assert not log_events(tmp_path, 1, "crash")
    assert log_events(tmp_path, 1, "link_lost") and log_events(tmp_path, 1, "link_back")
