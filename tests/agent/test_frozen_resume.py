"""Integration: a frozen agent process (SIGSTOP 3 s, SIGCONT) is taken back with `resume`.

Issue 8, bug 6 (agent side): while the process is frozen the autopilot's offboard-loss
failsafe holds the vehicle; after SIGCONT the agent sits in failsafe/hold with its reason
and does not take the vehicle back by itself. `resume` re-enters the swarm from there,
keeping the agent's target, and is refused with a reason when unsafe (here: on the
ground, and own position stale).
"""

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
    land,
    log_events,
    set_message_interval,
    swarm_on,
    take_off,
    write_mission,
)
from visswarm_fly.sitl import Fleet, FlightMode

pytestmark = [pytest.mark.integration, pytest.mark.timeout(200)]
GLOBAL_POSITION_INT = 33
TARGET = (0.0, 6.0, 6.0)


def test_frozen_agent_sits_in_failsafe_until_resumed(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav) as fleet:
        ground = GroundLink(zen, 1)
        try:
            agent = AgentProcess(1, mav, zen, 1, mission, tmp_path)
            with agents_running([agent]):
                ground.wait_for(1, lambda s: s.state == "idle", 30.0, "idle")
                refused = ground.command(1, "resume")
                assert refused.ack is not None and not refused.ack.accepted
                assert refused.ack.reason == "resume only from failsafe or hold, state is idle"

                take_off(ground, 1)
                swarm_on(ground, 1)
                ground.command(1, "target", position=TARGET)
                time.sleep(1.0)

                agent.signal(signal.SIGSTOP)
                end = time.monotonic() + 10.0
                while fleet.vehicles[0].state.mode is FlightMode.OFFBOARD:
                    assert time.monotonic() < end, "no offboard-loss failsafe"
                    time.sleep(0.1)
                time.sleep(3.0)
                agent.signal(signal.SIGCONT)
                s = ground.wait_for(1, lambda s: s.state in ("failsafe", "hold") and s.reason != "",
                                    10.0, "failsafe or hold after the freeze")  # fmt: skip
                # It stays there: the agent does not take the vehicle back by itself.
                time.sleep(3.0)  # the watchdog's braking (1 s) and hold are over
                s = ground.status(1)
                assert s is not None and s.state in ("failsafe", "hold"), s
                assert fleet.vehicles[0].state.mode is not FlightMode.OFFBOARD
                assert s.reason != ""

                # Unsafe: own position stale -> refused with the reason, nothing changes.
                set_message_interval(mav, 0, GLOBAL_POSITION_INT, -1)
                time.sleep(1.5)
                refused = ground.command(1, "resume")
                assert refused.ack is not None and not refused.ack.accepted
                assert refused.ack.reason.startswith("own position stale")
                assert refused.state in ("failsafe", "hold")
                set_message_interval(mav, 0, GLOBAL_POSITION_INT, 0)
                time.sleep(1.0)

                accepted = ground.command(1, "resume")
                assert accepted.ack is not None and accepted.ack.accepted, accepted.ack
                s = ground.wait_for(1, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD",
                                    10.0, "back in the swarm")  # fmt: skip
                assert s.target == TARGET and s.reason == ""  # the agent's target was kept
                ground.wait_for(1, lambda s: s.position is not None
                                and math.dist(s.position, TARGET) < 1.5, 30.0, "flies the target")
                land(ground, 1)
                assert agent.proc.poll() is None
            assert not log_events(tmp_path, 1, "crash")
        finally:
            ground.close()
