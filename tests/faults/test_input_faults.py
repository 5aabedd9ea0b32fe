"""Bad input from the network during a flight: a peer with stale stamps, junk on every key.

Neither may crash anything or reach a controller: each message is dropped and counted by
reason in the receiver's status (`dropped`), and the mission flies on.
"""

from __future__ import annotations

import time
from typing import Any

import pytest

from tests.faults.flight import SWARM, FaultFlight, FlightPlan
from tests.faults.junk import RawPeer, junk_payloads
from tests.faults.runner import FaultCase, FlightPool
from tests.machine import machine_starved

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]


def _endpoint(flight: FaultFlight, k: int) -> str:
    return f"tcp/127.0.0.1:{flight.zen + k}"


def _latest_dropped(flight: FaultFlight, k: int) -> dict[str, int]:
    assert flight.observer is not None
    seen = flight.observer.latest(k)
    return dict(seen.status.dropped) if seen is not None else {}


def _stale_peer(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    """A peer (joined to agents 1 and 2 only) puts agent 3's pose stamped 6 s ago: a second
    past the agents' 5 s limit (`max_stamp_age`), not on it (the agents' clock follows the
    autopilot's, a fraction of a millisecond behind the host's: a stamp exactly 5 s old
    would be stale or not by the loopback's delay)."""
    assert flight.observer is not None
    peer = RawPeer(SWARM, [_endpoint(flight, 1), _endpoint(flight, 2)], flight.zenoh_config)
    try:
        peer.stale_poses(3, age=6.0)
        time.sleep(6.0)
    finally:
        peer.close()
    time.sleep(1.0)  # the next status carries the counters
    states = {k: {s.status.state for s in flight.observer.since(k, swarm_on)} for k in (1, 2, 3)}
    drawn = [3 in s.status.neighbours for k in (1, 2)
             for s in flight.observer.since(k, swarm_on + 2.0)]  # fmt: skip
    return {"sent": peer.sent, "dropped": {k: _latest_dropped(flight, k) for k in (1, 2, 3)},
            "states": states, "drawn": sum(drawn) / max(1, len(drawn))}  # fmt: skip


# Its states check (no `hold`) fails if the machine stalls a loop past the 1 s
# `stall_timeout`: seen once under two busy loops (a 1.04 s stall, poses 0.46 s old at p99).
STALE = FaultCase(FlightPlan("stale-stamps"), _stale_peer, starved=machine_starved)


@pytest.mark.fault_case(STALE)
def test_peer_with_stale_stamps_is_dropped_as_stale(fault_flights: FlightPool) -> None:
    result = fault_flights.result(STALE)
    seen = result.seen
    assert seen["sent"] >= 30
    for k in (1, 2):  # every stale pose dropped and counted (a few may come after the status)
        assert seen["dropped"][k].get("pose.stale", 0) >= seen["sent"] - 15, seen["dropped"]
    # The real agent 3 stays drawn; nobody took the stale copy for its own id.
    assert seen["drawn"] > 0.9, seen["drawn"]
    assert "pose.duplicate_id" not in seen["dropped"][3], seen["dropped"]
    for states in seen["states"].values():
        assert states <= {"swarm", "landing", "idle"}, seen["states"]
    assert result.report.summary is not None and result.report.summary["outcome"] == "completed"
    result.report.assert_safe()


def _junk(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
    """4 s of junk on every pose/cmd/status/mission key, to every agent and the station."""
    assert flight.observer is not None
    peer = RawPeer(SWARM, [_endpoint(flight, k) for k in range(flight.n + 1)],
                   flight.zenoh_config)  # fmt: skip
    try:
        time.sleep(1.0)
        peer.spray(junk_payloads(SWARM), 4.0)
    finally:
        peer.close()
    time.sleep(1.5)
    states = {k: {s.status.state for s in flight.observer.since(k, swarm_on)} for k in (1, 2, 3)}
    errors = {k: {s.status.last_error for s in flight.observer.since(k, swarm_on)}
              for k in (1, 2, 3)}  # fmt: skip
    return {"sent": peer.sent, "dropped": {k: _latest_dropped(flight, k) for k in (1, 2, 3)},
            "states": states, "errors": errors}


JUNK = FaultCase(FlightPlan("junk"), _junk)


@pytest.mark.fault_case(JUNK)
def test_junk_on_every_key_is_dropped_and_counted(fault_flights: FlightPool) -> None:
    result = fault_flights.result(JUNK)
    seen = result.seen
    assert seen["sent"] > 500
    for k in (1, 2, 3):
        dropped = seen["dropped"][k]
        for reason in ("undecodable", "invalid", "wrong_version", "non_finite"):
            assert dropped.get(f"pose.{reason}", 0) > 0, (k, dropped)
            assert dropped.get(f"cmd.{reason}", 0) > 0, (k, dropped)
        assert "pose.duplicate_id" not in dropped, (k, dropped)
    for k, states in seen["states"].items():
        assert states <= {"swarm", "landing", "idle"}, (k, states)
    assert all(e <= {""} for e in seen["errors"].values()), seen["errors"]
    summary = result.report.summary
    assert summary is not None and summary["outcome"] == "completed", summary
    assert sum(summary["ground_dropped"].values()) > 0, summary["ground_dropped"]
    result.report.assert_safe()
