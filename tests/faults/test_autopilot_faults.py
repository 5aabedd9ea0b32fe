"""Autopilot-side faults: one vehicle's MAVLink dropped for 2 s, the SITL killed and
restarted while swarming, an agent frozen (SIGSTOP) for 3 s.

The expected reactions (issue 8; docs/agent.md's failsafe table): the agent enters
`failsafe` with a reason naming the autopilot link (`autopilot link lost`) within the link
timeout (1 s), keeps publishing status, keeps reconnecting, and when the link is back
reports the vehicle's real state (in the air holding, or on the ground) and accepts
commands again. A frozen agent: the autopilot's offboard-loss failsafe holds the vehicle;
after SIGCONT the agent reports `failsafe` (or `hold`, its watchdog's reaction to the frozen
loop) with its reason, the ground station shows it, and `visswarm-fly mission
resume K` (Command kind `resume`) takes it back into the swarm.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from typing import Any

import numpy as np
import pytest

from tests.faults.flight import SWARM, FaultFlight, FlightPlan, vehicle_state
from tests.faults.runner import FaultCase, FlightPool

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]

AIRBORNE = ("hold", "swarm", "goto", "failsafe")


def _link_reason(reason: str) -> bool:
    return "link" in reason.lower()


def resume(flight: FaultFlight, agent_id: int) -> subprocess.CompletedProcess[str]:
    """`visswarm-fly mission resume K` as an operator runs it, beside the running station."""
    # To the ground station too: it keeps the flight record of every command (peer mode
    # with gossip off delivers only to the peers a node is connected to).
    connect = [a for k in range(flight.n + 1)
               for a in ("--zenoh-connect", f"tcp/127.0.0.1:{flight.zen + k}")]  # fmt: skip
    return subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "mission", "resume", str(agent_id),
         "--swarm", SWARM, "--wait", "5", "--insecure",
         "--zenoh-config", str(flight.zenoh_config), *connect],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip


def swarming_again(flight: FaultFlight, agent_id: int,
                   answer: subprocess.CompletedProcess[str]) -> bool:
    """After an accepted `mission resume`: is the agent swarming (in OFFBOARD) within 15 s?"""
    assert flight.observer is not None
    if answer.returncode != 0:
        return False
    flight.observer.wait_for(agent_id, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD",
                             15.0, "swarm again", since=time.monotonic() - 1.0)  # fmt: skip
    return True


def _drop_mavlink(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    """Vehicle 2's MAVLink dropped (both ways) for 2 s while swarming."""
    assert flight.observer is not None and flight.mavlink_relay is not None
    time.sleep(1.0)
    flight.mavlink_relay.drop(2.0)
    dropped = time.monotonic()
    failsafe = flight.observer.wait_for(2, lambda s: s.state == "failsafe", 10.0, "failsafe",
                                        since=dropped)  # fmt: skip
    during = [s for s in flight.observer.since(2, dropped) if s.at <= dropped + 2.0]
    # Back: the autopilot's own mode (its offboard-loss hold) is known again, in the air.
    back = flight.observer.wait_for(
        2, lambda s: s.in_air and s.armed and s.flight_mode not in ("", "OFFBOARD"), 20.0,
        "the link back, in the air", since=dropped + 2.0)  # fmt: skip
    answer = resume(flight, 2)
    return {"failsafe_after": failsafe.at - dropped, "reason": failsafe.status.last_error,
            "statuses_during": len(during), "back_after": back.at - dropped,
            "back": back.status, "resume": answer, "swarming": swarming_again(flight, 2, answer)}


DROP_MAVLINK = FaultCase(FlightPlan("mavlink-drop", mavlink_relay=2), _drop_mavlink)


@pytest.mark.fault_case(DROP_MAVLINK)
def test_mavlink_dropped_2_s_failsafe_then_back(fault_flights: FlightPool) -> None:
    result = fault_flights.result(DROP_MAVLINK)
    seen = result.seen
    assert seen["failsafe_after"] <= 4.0 and _link_reason(seen["reason"]), seen
    assert seen["statuses_during"] >= 2, seen  # it keeps publishing while the link is down
    assert seen["back_after"] <= 15.0 and seen["back"].state in AIRBORNE, seen
    assert seen["resume"].returncode == 0, seen["resume"].stdout + seen["resume"].stderr
    assert seen["swarming"]
    result.report.assert_safe()


def _kill_sitl(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    """SIGKILL the SITL fleet while swarming; restart it 3 s later (vehicles on the ground)."""
    assert flight.observer is not None
    time.sleep(1.0)
    flight.signal("sitl", signal.SIGKILL)
    killed = time.monotonic()
    failsafe = {k: flight.observer.wait_for(k, lambda s: s.state == "failsafe", 10.0,
                                            "failsafe", since=killed)
                for k in (1, 2, 3)}  # fmt: skip
    time.sleep(max(0.0, killed + 3.0 - time.monotonic()))
    alive = {k: flight.children[f"agent-{k}"].running for k in (1, 2, 3)}
    during = {k: len(flight.observer.since(k, killed)) for k in (1, 2, 3)}
    flight.start_sitl()
    restarted = time.monotonic()
    on_ground = {k: flight.observer.wait_for(
        k, lambda s: not s.in_air and not s.armed, 30.0, "the real state (on the ground)",
        since=restarted) for k in (1, 2, 3)}  # fmt: skip
    return {
        "failsafe_after": {k: s.at - killed for k, s in failsafe.items()},
        "reasons": {k: s.status.last_error for k, s in failsafe.items()},
        "alive": alive, "statuses_during": during,
        "on_ground_after": {k: s.at - restarted for k, s in on_ground.items()},
    }  # fmt: skip


KILL_SITL = FaultCase(FlightPlan("sigkill-sitl"), _kill_sitl)


@pytest.mark.fault_case(KILL_SITL)
def test_sitl_killed_and_restarted_agents_failsafe_then_report_the_ground(
    fault_flights: FlightPool,
) -> None:
    result = fault_flights.result(KILL_SITL)
    seen = result.seen
    assert all(t <= 4.0 for t in seen["failsafe_after"].values()), seen
    assert all(_link_reason(r) for r in seen["reasons"].values()), seen
    assert all(seen["alive"].values()), seen  # no agent ended with its vehicle's link gone
    assert all(n >= 4 for n in seen["statuses_during"].values()), seen  # 2 Hz for 3 s
    assert all(t <= 25.0 for t in seen["on_ground_after"].values()), seen
    # The station's own outcome after a failsafe nobody resumed is its business (tests/ground).
    result.report.assert_safe({"sitl": -signal.SIGKILL}, ignore=("ground",))


def _freeze_agent(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    """SIGSTOP agent 2 for 3 s; the autopilot holds; after SIGCONT `mission resume 2`."""
    assert flight.observer is not None
    time.sleep(1.0)
    flight.signal("agent-2", signal.SIGSTOP)
    stopped = time.monotonic()
    time.sleep(1.5)  # past COM_OF_LOSS_T (1 s): the autopilot holds
    first = vehicle_state(flight.mav, 1, 1.0)
    time.sleep(max(0.0, stopped + 3.0 - time.monotonic()))
    second = vehicle_state(flight.mav, 1, 1.0)
    flight.signal("agent-2", signal.SIGCONT)
    resumed = time.monotonic()
    # It does not take the vehicle back by itself: failsafe (or hold) with its reason.
    stopped_swarming = flight.observer.wait_for(
        2, lambda s: s.state in ("failsafe", "hold") and bool(s.last_error), 10.0,
        "failsafe or hold with a reason", since=resumed)  # fmt: skip
    time.sleep(2.0)
    log = flight.ground_log()
    shown = "agent 2 in failsafe" in log or "agent 2 (hold)" in log
    answer = resume(flight, 2)
    return {"held": (first, second), "failsafe_after": stopped_swarming.at - resumed,
            "state": stopped_swarming.status.state, "reason": stopped_swarming.status.last_error,
            "ground_shows": shown, "resume": answer,
            "swarming": swarming_again(flight, 2, answer)}  # fmt: skip


FREEZE = FaultCase(FlightPlan("sigstop-agent"), _freeze_agent)


@pytest.mark.fault_case(FREEZE)
def test_frozen_agent_autopilot_holds_then_mission_resume(fault_flights: FlightPool) -> None:
    result = fault_flights.result(FREEZE)
    seen = result.seen
    first, second = seen["held"]
    assert first is not None and second is not None
    assert second.armed and second.altitude > 3.0, second
    moved = np.hypot(second.position_ned[0] - first.position_ned[0],
                     second.position_ned[1] - first.position_ned[1])  # fmt: skip
    assert moved < 1.0, seen["held"]  # held, not drifting on the last setpoint
    assert seen["failsafe_after"] <= 5.0 and seen["reason"], seen
    assert seen["ground_shows"], "the ground station does not show the failsafe"
    assert seen["resume"].returncode == 0, seen["resume"].stdout + seen["resume"].stderr
    assert "agent 2: resume accepted" in seen["resume"].stdout
    assert seen["swarming"]
    result.report.assert_safe()
