"""Integration: the autopilot (a real SITL process) is SIGKILLed while the agent swarms.

Issue 8, bug 1: the agent must not crash. It enters failsafe with reason "autopilot link
lost", keeps publishing status, refuses commands while the link is gone, and when the SITL
is started again on the same ports it reports the vehicle's real state (the restarted stub
is on the ground: idle) and flies again on command. Its log's exit code is the real one.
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
from visswarm_fly.agent.lifecycle import LINK_BACK_GROUND, LINK_LOST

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
