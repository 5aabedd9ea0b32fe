"""One real process fault, with real processes: the SITL fleet SIGKILLed while the swarm
flies, restarted 3 s later (its vehicles then on the ground, as a rebooted autopilot's).

The reactions (docs/agent.md's failsafe table): every agent enters `failsafe` with a reason
naming the autopilot link, keeps running and publishing its status (no agent ends while
its vehicle's link is gone), keeps reconnecting, and once the autopilot answers again
reports the vehicle's real state: on the ground, disarmed. The other faults are rehearsed
on virtual time (tests/rehearsal); this is what only a real killed process shows: MAVSDK's
own link loss and reconnection against a stub that really went away.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from tests.rehearsal.flight import fault_mission
from visswarm_fly.launch.local_flight import FlightPlan, LocalFlight, warm_up

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]

AGENTS = (1, 2, 3)


def test_sitl_killed_and_restarted_agents_failsafe_then_report_the_ground(
    tmp_path: Path,
) -> None:
    mission = fault_mission(3, "sigkill-sitl")
    warm_up(tmp_path / "warm-up", mission)  # no agent compiles its kernels at swarm on
    flight = LocalFlight(tmp_path / "flight", FlightPlan("sigkill-sitl", mission))
    try:
        flight.start()
        flight.wait_swarming()
        observer = flight.observer
        assert observer is not None
        time.sleep(1.0)
        flight.signal("sitl", signal.SIGKILL)
        killed = time.monotonic()
        # Generous bounds (real time on a busy machine): the link timeout is 1 s.
        failsafe = {k: observer.wait_for(k, lambda s: s.state == "failsafe", 10.0, "failsafe",
                                         since=killed) for k in AGENTS}  # fmt: skip
        time.sleep(max(0.0, killed + 3.0 - time.monotonic()))
        alive = {k: flight.children[f"agent-{k}"].running for k in AGENTS}
        during = {k: len(observer.since(k, killed)) for k in AGENTS}
        flight.start_sitl()
        restarted = time.monotonic()
        for k in AGENTS:
            observer.wait_for(k, lambda s: not s.in_air and not s.armed, 60.0,
                              "the real state (on the ground)", since=restarted)  # fmt: skip
        report = flight.finish(150.0)
    finally:
        flight.close()
    for k, seen in failsafe.items():
        assert "link" in seen.status.last_error.lower(), (k, seen)
    assert all(alive.values()), alive  # no agent ended with its vehicle's link gone
    assert all(n >= 2 for n in during.values()), during  # it kept publishing (2 Hz for 3 s)
    # The station's own outcome after a failsafe nobody resumed is its business (tests/ground).
    report.assert_safe({"sitl": -signal.SIGKILL}, ignore=("ground",))
