"""Network faults between the nodes, rehearsed at the shipped timeouts: one agent cut off
from everyone (its peers and the ground station) for 3 s; one agent's every link 300 ms
late, and 150 ± 50 ms late, from the swarm on to the end (ordered, as a TCP link is)."""

from __future__ import annotations

import asyncio
import statistics
from pathlib import Path

import pytest

from tests.rehearsal.flight import RehearsedFlight, fault_mission
from visswarm_fly.rehearsal.bus import LinkModel
from visswarm_fly.rehearsal.operator import Action
from visswarm_fly.rehearsal.runner import Rehearsal

pytestmark = pytest.mark.timeout(300)

CUT_AT, CUT_FOR = 2.0, 3.0  # s of mission time, s


async def _cut_3_from_the_ground(rehearsal: Rehearsal) -> None:
    rehearsal.bus.cut("ground", "agent-3")
    await asyncio.sleep(CUT_FOR)
    rehearsal.bus.mend("ground", "agent-3")


def test_one_agent_cut_off_for_3_s_swarms_on_alone_and_rejoins(tmp_path: Path) -> None:
    flight = RehearsedFlight(tmp_path / "run", fault_mission(3, "partition"),
                             faults=(f"partition:3/1,2@{CUT_AT:g}+{CUT_FOR:g}",),
                             actions=(Action(CUT_AT, _cut_3_from_the_ground, "cut 3"),))
    summary = flight.run()
    cut = flight.t0 + CUT_AT
    seen = flight.observer
    # Both sides forget each other: peer_timeout (0.5 s) and a 2 Hz status.
    for k in (1, 2):
        forgotten = seen.first(k, lambda s: 3 not in s.neighbours, cut, "agent 3 forgotten")
        assert forgotten.at - cut <= 0.5 + 0.5 + 0.1, forgotten
    alone = seen.first(3, lambda s: not s.neighbours, cut, "no neighbours")
    assert alone.at - cut <= 1.1, alone
    # Alone, it swarms on in place; 3 s without the ground station is inside
    # ground_hold_after (5 s), so nothing else happens; the others fly on.
    mended = cut + CUT_FOR
    for k in (1, 2, 3):
        states = {s.status.state for s in seen.since(k, flight.t0, mended + 1.0)}
        assert states == {"swarm"}, (k, states)
    for k in (1, 2):
        back = seen.first(k, lambda s: 3 in s.neighbours, mended, "agent 3 again")
        assert back.at - mended <= 1.0, back
    again = seen.first(3, lambda s: {1, 2} <= set(s.neighbours), mended, "1 and 2 again")
    assert again.at - mended <= 1.0, again
    assert summary["outcome"] == "completed" and summary["refused"] == [], summary["refused"]
    flight.assert_safe()


def _late_3(name: str, delay: float, jitter: float, tmp_path: Path) -> RehearsedFlight:
    """Agent 3's every link (both ways) `delay` ± `jitter` s later than the mission's
    network (`observation.fadar`), in order, from mission time 0 on."""
    holder: list[RehearsedFlight] = []

    async def impair(rehearsal: Rehearsal) -> None:
        base = rehearsal.bus.default_link
        model = LinkModel(base.delay + delay, jitter, base.loss, ordered=True)
        holder[0].impair(("agent-3",), model)

    flight = RehearsedFlight(tmp_path / "run", fault_mission(3, name),
                             actions=(Action(0.0, impair, "impair 3"),))
    holder.append(flight)
    flight.run()
    return flight


def test_one_agent_300_ms_late_still_flies_the_mission(tmp_path: Path) -> None:
    flight = _late_3("delay-300ms", 0.3, 0.0, tmp_path)
    since = flight.t0 + 2.0  # what was on its way before has arrived
    drawn = [3 in s.status.neighbours for k in (1, 2) for s in flight.observer.since(k, since)
             if s.status.state == "swarm"]
    # A pose 0.3 s late is still inside peer_timeout (0.5 s): agent 3 stays drawn.
    assert sum(drawn) / len(drawn) >= 0.9, sum(drawn) / len(drawn)
    for k in (1, 2, 3):  # no failsafe: nobody held or left the swarm before the landing
        statuses = flight.observer.since(k, flight.t0)
        assert {s.status.state for s in statuses} <= {"swarm", "landing", "idle"}, k
        assert {s.status.last_error for s in statuses} <= {""}, k
    assert flight.summary["outcome"] == "completed", flight.summary["outcome"]
    flight.assert_safe()


def test_one_agent_150_ms_late_flies_safely_and_its_pose_age_shows(tmp_path: Path) -> None:
    flight = _late_3("delay-150ms", 0.15, 0.05, tmp_path)
    since = flight.t0 + 2.0
    for k, other in ((1, 2), (2, 1)):
        ages: dict[int, list[float]] = {3: [], other: []}
        for seen in flight.observer.since(k, since):
            if seen.status.state == "swarm":
                for peer, age in (seen.status.pose_ages or {}).items():
                    if peer in ages:
                        ages[peer].append(age)
        assert len(ages[3]) >= 5 and len(ages[other]) >= 5, ages
        late, direct = statistics.median(ages[3]), statistics.median(ages[other])
        # At least 150 ms on the way, on top of what the direct peer's poses take (the
        # status samples the ages at 2 Hz, in step with the 10 Hz poses: a phase, not noise)
        assert late >= 0.15 and late > direct + 0.07, (k, late, direct)
    for k in (1, 2, 3):
        states = {s.status.state for s in flight.observer.since(k, flight.t0)}
        assert states <= {"swarm", "landing", "idle"}, (k, states)
    assert flight.summary["outcome"] == "completed", flight.summary["outcome"]
    flight.assert_safe()
