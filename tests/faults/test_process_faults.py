"""Process faults, real processes: an agent SIGKILLed in flight, the ground station SIGKILLed.

Each flight: 3 SITL vehicles, 3 agents, the ground station (tests/faults/flight.py). Every
test also asserts what `FlightReport.assert_safe` checks: no traceback in any log, the
exit codes, no pair closer than 3 m, every vehicle landed and disarmed at the end.
"""

from __future__ import annotations

import json
import signal
import time
from typing import Any

import numpy as np
import pytest

from tests.faults.flight import FaultFlight, FlightPlan, pilot_lands, vehicle_state
from tests.faults.runner import FaultCase, FlightPool

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]


def _silent_peers(flight: FaultFlight, k: int) -> list[list[int]]:
    """Agent k's `silent_peers` log events: the ids it drew where they were last heard."""
    events = []
    for path in sorted((flight.logs / f"agent-{k}").glob("*.jsonl")):
        for line in path.read_text(errors="replace").splitlines():
            entry = json.loads(line)
            if entry.get("event") == "silent_peers":
                events.append(list(entry["ids"]))
    return events


def _kill_agent(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    """SIGKILL agent 3 while swarming; the autopilot holds; a pilot lands it; restart."""
    assert flight.observer is not None
    time.sleep(1.0)
    before = vehicle_state(flight.mav, 2)
    flight.signal("agent-3", signal.SIGKILL)
    killed = time.monotonic()
    forgotten = {
        k: flight.observer.wait_for(k, lambda s: 3 not in s.neighbours, 10.0,
                                    "agent 3 forgotten", since=killed).at - killed
        for k in (1, 2)
    }  # fmt: skip
    time.sleep(max(0.0, killed + 4.0 - time.monotonic()))
    held = vehicle_state(flight.mav, 2)  # 4 s later: the autopilot's offboard-loss hold
    silent = {k: _silent_peers(flight, k) for k in (1, 2)}
    pilot_lands(flight.mav, 2)
    end = time.monotonic() + 40.0
    while not ((s := vehicle_state(flight.mav, 2, 2.0)) and s.landed and not s.armed):
        assert time.monotonic() < end, f"vehicle 3 not down after the pilot's land: {s}"
        time.sleep(0.5)
    flight.start_agent(3)  # the operator's way back: the vehicle is on the ground
    back = flight.observer.wait_for(3, lambda s: s.state == "idle" and not s.in_air, 60.0,
                                    "agent 3 back, idle", since=time.monotonic())
    return {"forgotten": forgotten, "before": before, "held": held, "back": back.status,
            "silent": silent}


KILL_AGENT = FaultCase(FlightPlan("sigkill-agent"), _kill_agent)


@pytest.mark.fault_case(KILL_AGENT)
def test_sigkill_agent_autopilot_holds_peers_draw_it(fault_flights: FlightPool) -> None:
    result = fault_flights.result(KILL_AGENT)
    seen = result.seen
    # The others forget it at once (liveliness) or within peer_timeout 0.5 s (+ status 2 Hz).
    assert all(t < 3.0 for t in seen["forgotten"].values()), seen["forgotten"]
    # ... and still draw it where it was last heard (flight.silent_peer_hold 60 s).
    assert all([3] in events for events in seen["silent"].values()), seen["silent"]
    # The autopilot held the vehicle in the air where it was (offboard loss -> hold).
    before, held = seen["before"], seen["held"]
    assert before is not None and held is not None
    assert held.armed and not held.landed and held.altitude > 3.0, held
    moved = np.hypot(held.position_ned[0] - before.position_ned[0],
                     held.position_ned[1] - before.position_ned[1])
    assert moved < 3.0, (before, held)
    result.report.assert_safe({"agent-3": -signal.SIGKILL})


def _kill_ground(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    """SIGKILL the ground station while swarming: the agents' ground-silence failsafe acts."""
    assert flight.observer is not None
    time.sleep(1.0)
    flight.signal("ground", signal.SIGKILL)
    killed = time.monotonic()
    held = {k: flight.observer.wait_for(k, lambda s: s.state == "hold", 15.0, "hold",
                                        since=killed) for k in (1, 2, 3)}  # fmt: skip
    landing = {k: flight.observer.wait_for(k, lambda s: s.state in ("landing", "idle"), 40.0,
                                           "landing", since=killed) for k in (1, 2, 3)}  # fmt: skip
    return {
        "hold_after": {k: s.at - killed for k, s in held.items()},
        "hold_reason": {k: s.status.last_error for k, s in held.items()},
        "land_after": {k: s.at - killed for k, s in landing.items()},
    }


KILL_GROUND = FaultCase(FlightPlan("sigkill-ground"), _kill_ground)


@pytest.mark.fault_case(KILL_GROUND)
def test_sigkill_ground_station_agents_hold_then_land(fault_flights: FlightPool) -> None:
    result = fault_flights.result(KILL_GROUND)
    seen = result.seen
    # ground_hold_after 5 s, ground_land_after 10 s of silence (the station's last heartbeat
    # came up to 1 s before the kill); generous upper bounds for a busy machine.
    assert all(3.5 <= t <= 9.0 for t in seen["hold_after"].values()), seen
    assert all("ground station silent" in r for r in seen["hold_reason"].values()), seen
    assert all(8.5 <= t <= 16.0 for t in seen["land_after"].values()), seen
    result.report.assert_safe({"ground": -signal.SIGKILL})
