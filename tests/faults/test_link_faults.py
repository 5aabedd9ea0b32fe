"""Zenoh link faults through the TCP relay: one agent partitioned for 3 s, one delayed 300 ms.

Agent 3's every Zenoh link (its connects and everyone's connects to it) passes the relay;
the observer reaches agent 3 directly, so it sees agent 3's side of the partition too.
"""

from __future__ import annotations

import time
from typing import Any

import pytest

from tests.faults.flight import FaultFlight, FlightPlan
from tests.faults.runner import FaultCase, FlightPool

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]


def _partition(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    assert flight.observer is not None and flight.zenoh_relay is not None
    time.sleep(1.0)
    connections = flight.zenoh_relay.stats.connections
    flight.zenoh_relay.cut(3.0)
    cut = time.monotonic()
    forgotten = {
        k: flight.observer.wait_for(k, lambda s: 3 not in s.neighbours, 10.0,
                                    "agent 3 forgotten", since=cut).at - cut
        for k in (1, 2)
    }  # fmt: skip
    alone = flight.observer.wait_for(3, lambda s: not s.neighbours, 10.0, "no neighbours",
                                     since=cut).at - cut  # fmt: skip
    others = {k: flight.observer.since(k, cut) for k in (1, 2)}
    rejoined = {
        k: flight.observer.wait_for(k, lambda s: 3 in s.neighbours, 30.0, "agent 3 again",
                                    since=cut + 3.0).at - cut
        for k in (1, 2)
    }  # fmt: skip
    sees_again = flight.observer.wait_for(3, lambda s: {1, 2} <= set(s.neighbours), 30.0,
                                          "1 and 2 again", since=cut + 3.0).at - cut
    states_3 = {s.status.state for s in flight.observer.since(3, swarm_on)
                if s.at < cut + sees_again}  # fmt: skip
    return {
        "forgotten": forgotten, "alone": alone, "states_3": states_3, "rejoined": rejoined,
        "sees_again": sees_again,
        "others_states": {k: {s.status.state for s in v} for k, v in others.items()},
        "reconnected": flight.zenoh_relay.stats.connections - connections,
        "refused": flight.zenoh_relay.stats.refused,
    }  # fmt: skip


# Ground silence 8 s before a hold: the 3 s cut plus Zenoh's reconnect (1 s backoff, more on
# a busy machine) must not read as a lost ground station (tests/rehearsal/test_process_faults.py
# rehearses that reaction).
PARTITION = FaultCase(
    FlightPlan("partition", zenoh_relay=3,
               flight={"ground_hold_after": 8.0, "ground_land_after": 16.0}),
    _partition,
)  # fmt: skip


@pytest.mark.fault_case(PARTITION)
def test_partition_of_one_agent_for_3_s(fault_flights: FlightPool) -> None:
    result = fault_flights.result(PARTITION)
    seen = result.seen
    # Both sides forget each other: liveliness at once, or peer_timeout 0.5 s (+ status 2 Hz).
    assert all(t < 3.0 for t in seen["forgotten"].values()), seen
    assert seen["alone"] < 3.0, seen
    # Alone, it swarms on in place (its target is where the swarm went on): 3 s without
    # the ground station is inside ground_hold_after (5 s), so nothing else happens.
    assert seen["states_3"] == {"swarm"}, seen
    assert seen["others_states"] == {1: {"swarm"}, 2: {"swarm"}}, seen  # they fly on
    # The links come back by themselves once the relay lets them (Zenoh's connect retry).
    assert all(t < 20.0 for t in seen["rejoined"].values()) and seen["sees_again"] < 20.0, seen
    assert seen["reconnected"] >= 1 and seen["refused"] >= 0
    result.report.assert_safe()


def _delay(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    """Agent 3's Zenoh traffic 300 ms late (both ways) from the swarm on to the end."""
    assert flight.observer is not None and flight.zenoh_relay is not None
    relay = flight.zenoh_relay
    relay.impair(delay=0.3)
    delayed = time.monotonic() + 2.0  # what was queued before has gone through by then
    carried = relay.stats.forwarded
    flight.wait_ground("landing: done", 120.0)
    seen_3 = [3 in s.status.neighbours for k in (1, 2) for s in flight.observer.since(k, delayed)
              if s.status.state == "swarm"]  # fmt: skip
    states = {k: {s.status.state for s in flight.observer.since(k, swarm_on)} for k in (1, 2, 3)}
    errors = {k: {s.status.last_error for s in flight.observer.since(k, swarm_on)}
              for k in (1, 2, 3)}  # fmt: skip
    return {"carried": relay.stats.forwarded - carried, "cuts": relay.stats.cuts,
            "drawn": sum(seen_3) / max(1, len(seen_3)), "states": states,
            "errors": errors}  # fmt: skip


DELAY = FaultCase(FlightPlan("delay-300ms", zenoh_relay=3), _delay)


@pytest.mark.fault_case(DELAY)
def test_one_agent_delayed_300_ms_still_flies_the_mission(fault_flights: FlightPool) -> None:
    result = fault_flights.result(DELAY)
    seen = result.seen
    # Everything of agent 3 went through the delaying relay (its delay: test_relay.py).
    # (A status's neighbour age counts from the pose's arrival, so it does not show it.)
    assert seen["carried"] > 10_000 and seen["cuts"] == 0, seen
    # A pose 0.3 s late is still inside peer_timeout (0.5 s): agent 3 stays drawn.
    assert seen["drawn"] >= 0.5, seen["drawn"]
    # No failsafe: nobody held or left the swarm before the landing; no error reported.
    for k, states in seen["states"].items():
        assert states <= {"swarm", "landing", "idle"}, (k, states)
    assert all(e <= {""} for e in seen["errors"].values()), seen["errors"]
    assert result.report.summary is not None and result.report.summary["outcome"] == "completed"
    result.report.assert_safe()
