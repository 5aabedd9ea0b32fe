"""Impaired link, real flight: agent 3's Zenoh traffic 150 ms ± 50 ms late (both ways) from
the swarm on to the end, latency compensation on (the default). The flight completes, no
pair comes within 3 m, and the others report agent 3's poses as old as the relay makes
them (status `pose_ages`: the sender's stamp to now, on the agents' synchronised clocks).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import pytest

from tests.faults.flight import FaultFlight, FlightPlan
from tests.faults.runner import FaultCase, FlightPool

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]


def _impair(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    assert flight.observer is not None and flight.zenoh_relay is not None
    flight.zenoh_relay.impair(delay=0.15, jitter=0.05)
    delayed = time.monotonic() + 2.0  # what was queued before has gone through by then
    flight.wait_ground("landing: done", 120.0)
    ages: dict[int, dict[int, list[float]]] = {1: {2: [], 3: []}, 2: {1: [], 3: []}}
    for k, peers in ages.items():
        for seen in flight.observer.since(k, delayed):
            if seen.status.state == "swarm" and seen.status.pose_ages:
                for peer, age in seen.status.pose_ages.items():
                    if peer in peers:
                        peers[peer].append(age)
    states = {k: {s.status.state for s in flight.observer.since(k, swarm_on)} for k in (1, 2, 3)}
    return {"ages": ages, "states": states, "stalled": flight.zenoh_relay.stats.stalled}


IMPAIRED = FaultCase(FlightPlan("delay-150ms-jitter", zenoh_relay=3), _impair)


@pytest.mark.fault_case(IMPAIRED)
def test_one_agent_150_ms_late_flies_safely_and_its_pose_age_shows(
    fault_flights: FlightPool,
) -> None:
    result = fault_flights.result(IMPAIRED)
    seen = result.seen
    ages = seen["ages"]
    for k, other in ((1, 2), (2, 1)):
        assert len(ages[k][3]) >= 5 and len(ages[k][other]) >= 5, seen
        late, direct = statistics.median(ages[k][3]), statistics.median(ages[k][other])
        # 150 ms on the way (± 50 ms), on top of what the direct peer's poses take; generous
        # for a loaded machine, where both grow together.
        assert late > 0.1 and late > direct + 0.07, (k, late, direct)
    for k, states in seen["states"].items():
        assert states <= {"swarm", "landing", "idle"}, (k, states)
    assert result.report.summary is not None and result.report.summary["outcome"] == "completed"
    result.report.assert_safe()  # every step, no pair below 3 m, all down and disarmed
