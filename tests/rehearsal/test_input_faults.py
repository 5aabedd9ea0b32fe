"""Bad input from the network during a rehearsed flight: a peer with stale stamps, junk on
every key. Neither may crash anything or reach a controller: each message is dropped and
counted by reason in the receiver's status (`dropped`), and the mission flies on."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from tests.rehearsal.flight import RehearsedFlight, Seen, fault_mission
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.messages import Pose, encode_pose
from visswarm_fly.launch.junk import ORIGIN_ALT, ORIGIN_LAT, ORIGIN_LON, junk_payloads, oversized
from visswarm_fly.rehearsal.bus import BusSession
from visswarm_fly.rehearsal.operator import Action
from visswarm_fly.rehearsal.runner import Rehearsal

pytestmark = pytest.mark.timeout(300)


class RawPeer:
    """A node of its own on the bus that puts what it is told (and counts it)."""

    def __init__(self, rehearsal: Rehearsal, name: str) -> None:
        self.session: BusSession = rehearsal.bus.session(name, rehearsal.operator.loop)
        self.sent = 0

    def put(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload)
        self.sent += 1


def _dropped(seen: list[Seen]) -> dict[str, int]:
    return dict(seen[-1].status.dropped) if seen else {}


def _states(flight: RehearsedFlight) -> dict[int, set[str]]:
    return {k: {s.status.state for s in flight.observer.since(k, flight.t0)} for k in (1, 2, 3)}


def test_peer_with_stale_stamps_is_dropped_as_stale(tmp_path: Path) -> None:
    peers: list[RawPeer] = []

    async def stale_poses(rehearsal: Rehearsal) -> None:
        """Agent 3's pose stamped 6 s ago at 10 Hz for 6 s: a second past the agents' 5 s
        limit (`max_stamp_age`), its sequence far ahead of the real agent's; it reaches
        agents 1 and 2 only (agent 3 hearing its own id from another node is a duplicate
        id, a reaction of its own)."""
        peer = RawPeer(rehearsal, "stale-peer")
        peers.append(peer)
        for other in ("agent-3", "ground", "observer"):
            rehearsal.bus.cut("stale-peer", other)
        clock = rehearsal.world.clock
        for seq in range(10**12, 10**12 + 60):
            pose = Pose(id=3, seq=seq, stamp=clock.time() - 6.0, lat=ORIGIN_LAT,
                        lon=ORIGIN_LON, alt=ORIGIN_ALT + 5.0, vel_ned=(0.0, 0.0, 0.0))
            peer.put(keys.pose_key(rehearsal.swarm, 3), encode_pose(pose))
            await asyncio.sleep(0.1)

    flight = RehearsedFlight(tmp_path / "run", fault_mission(3, "stale-stamps"),
                             actions=(Action(1.0, stale_poses, "stale poses"),))
    summary = flight.run()
    (peer,) = peers
    end = flight.t0 + 1.0 + 6.0 + 1.0  # the next status after the last stale pose
    for k in (1, 2):
        dropped = _dropped(flight.observer.since(k, flight.t0, end))
        assert dropped.get("pose.stale", 0) >= peer.sent == 60, (k, dropped)
    drawn = [3 in s.status.neighbours for k in (1, 2)
             for s in flight.observer.since(k, flight.t0 + 2.0, end)]
    assert all(drawn), drawn  # the real agent 3 stays drawn
    assert "pose.duplicate_id" not in _dropped(flight.observer.since(3, flight.t0))
    for k, states in _states(flight).items():
        assert states <= {"swarm", "landing", "idle"}, (k, states)
    assert summary["outcome"] == "completed", summary["outcome"]
    flight.assert_safe()


def test_junk_on_every_key_is_dropped_and_counted(tmp_path: Path) -> None:
    peers: list[RawPeer] = []

    async def spray(rehearsal: Rehearsal) -> None:
        """An oversized payload on every key once, then every junk payload on every key
        twice a second for 4 s."""
        peer = RawPeer(rehearsal, "junk-peer")
        peers.append(peer)
        junk = junk_payloads(rehearsal.swarm, rehearsal.world.clock.time())
        for key in junk:
            peer.put(key, oversized(b""))
        for _ in range(8):
            for key, payloads in junk.items():
                for payload in payloads:
                    peer.put(key, payload)
            await asyncio.sleep(0.5)

    flight = RehearsedFlight(tmp_path / "run", fault_mission(3, "junk"),
                             actions=(Action(1.0, spray, "junk"),))
    summary = flight.run()
    assert peers[0].sent > 500
    for k in (1, 2, 3):
        dropped = _dropped(flight.observer.since(k, flight.t0))
        for reason in ("undecodable", "invalid", "wrong_version", "non_finite"):
            assert dropped.get(f"pose.{reason}", 0) > 0, (k, dropped)
            assert dropped.get(f"cmd.{reason}", 0) > 0, (k, dropped)
        assert "pose.duplicate_id" not in dropped, (k, dropped)
    for k, states in _states(flight).items():
        assert states <= {"swarm", "landing", "idle"}, (k, states)
    errors = {s.status.last_error for k in (1, 2, 3) for s in flight.observer.since(k, flight.t0)}
    assert errors <= {""}, errors
    assert summary["outcome"] == "completed", summary["outcome"]
    assert sum(summary["ground_dropped"].values()) > 0, summary["ground_dropped"]
    flight.assert_safe()
