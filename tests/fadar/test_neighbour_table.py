"""The neighbour table: what is accepted, what is dropped and counted, when peers go."""

from __future__ import annotations

import json

import numpy as np
import pytest

from visswarm_fly.fadar.geodesy import enu_to_geodetic
from visswarm_fly.fadar.messages import SCHEMA_VERSION, Pose, encode_pose
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.mission.schema import Origin

ORIGIN = Origin()
WALL = 1.7e9


def pose_at(agent_id: int, seq: int, enu: tuple[float, float, float], stamp: float = WALL,
            state: str = "swarm") -> Pose:
    lat, lon, alt = enu_to_geodetic(np.array(enu), ORIGIN)
    return Pose(id=agent_id, seq=seq, stamp=stamp, lat=float(lat), lon=float(lon),
                alt=float(alt), vel_ned=(1.0, 2.0, -0.5), fix_type=6, state=state)


def key(agent_id: int | str) -> str:
    return f"visswarm/visswarm/pose/{agent_id}"


GOOD = encode_pose(pose_at(2, 0, (0, 0, 10)))


def table(**kwargs: object) -> NeighbourTable:
    return NeighbourTable(ORIGIN, known_ids=range(1, 6), own_id=1, **kwargs)  # type: ignore[arg-type]


def test_accepted_pose_is_in_local_enu() -> None:
    t = table()
    n = t.offer_payload(key(2), encode_pose(pose_at(2, 0, (10.0, -20.0, 15.0))), 100.0, WALL)
    assert n is not None
    assert np.allclose(n.position, (10.0, -20.0, 15.0), atol=1e-3)
    assert n.velocity == (2.0, 1.0, 0.5)  # NED (1, 2, -0.5) -> ENU (east, north, up)
    ids, positions = t.positions(100.1)
    assert ids == (2,) and positions.shape == (1, 3)
    assert t.ages(100.1)[2] == pytest.approx(0.1)
    assert not t.dropped


def test_only_airborne_peers_not_climbing_or_landing_are_drawn() -> None:
    """As in the simulator: peers on the ground, taking off or landing are not drawn (a
    landed peer drawn would pull the swarm down); they are still heard (status)."""
    t = table()
    states = {2: "idle", 3: "taking_off", 4: "landing", 5: "swarm"}
    for agent_id, state in states.items():
        pose = pose_at(agent_id, 0, (6.0 * agent_id, 0.0, 10.0), state=state)
        assert t.offer_payload(key(agent_id), encode_pose(pose), 100.0, WALL) is not None
    ids, positions = t.positions(100.1)
    assert ids == (5,) and positions.shape == (1, 3)
    assert set(t.ages(100.1)) == {2, 3, 4, 5}
    for drawn in ("hold", "goto", "failsafe"):
        t.offer_payload(key(2), encode_pose(pose_at(2, 9, (12.0, 0.0, 10.0), state=drawn)),
                        100.2, WALL)
        assert t.positions(100.3)[0] == (2, 5), drawn
        t.forget(2)


def test_peer_timeout_forgets_and_restart_is_accepted() -> None:
    t = table(peer_timeout=0.5)
    t.offer_payload(key(3), encode_pose(pose_at(3, 40, (0.0, 0.0, 10.0))), 10.0, WALL)
    assert [n.id for n in t.current(10.4)] == [3]
    assert t.current(10.6) == []
    assert t.positions(10.6)[1].shape == (0, 3)
    # Forgotten: a restarted agent whose sequence starts again at 0 is accepted.
    assert t.offer_payload(key(3), encode_pose(pose_at(3, 0, (0.0, 0.0, 10.0))), 11.0, WALL)


def test_a_peer_fallen_silent_while_drawn_is_drawn_where_it_was_last_heard() -> None:
    """Its agent killed or frozen, its vehicle held in the air by the autopilot (a peer
    that forgot such a vehicle could fly into it): no longer heard
    (not in `current`, the status's neighbours), still drawn, not moved, until silent_hold s
    after its last pose; a peer last heard landing is not kept; a new pose ends it."""
    t = table(peer_timeout=0.5, silent_hold=30.0)
    t.offer_payload(key(3), encode_pose(pose_at(3, 40, (4.0, 0.0, 10.0))), 10.0, WALL)
    t.offer_payload(key(4), encode_pose(pose_at(4, 7, (9.0, 0.0, 10.0), state="landing")),
                    10.0, WALL)
    assert t.current(10.6) == [] and t.ages(10.6) == {}
    assert [n.id for n in t.silent(10.6)] == [3]
    ids, positions = t.positions(10.6)
    assert ids == (3,) and np.allclose(positions, [[4.0, 0.0, 10.0]], atol=1e-3)
    assert [n.id for n in t.silent(39.9)] == [3] and t.silent(40.1) == []
    # Heard again (a restarted agent, its sequence from 0): drawn from its poses again.
    t.offer_payload(key(3), encode_pose(pose_at(3, 41, (4.0, 0.0, 10.0))), 20.0, WALL)
    t.current(20.6)
    assert t.offer_payload(key(3), encode_pose(pose_at(3, 0, (5.0, 0.0, 10.0))), 21.0, WALL)
    assert t.silent(21.1) == [] and [n.id for n in t.drawn(21.1)] == [3]
    # Its liveliness token gone (killed): silent at once; a new mission forgets it all.
    t.liveliness(3, False)
    assert t.current(21.2) == [] and [n.id for n in t.silent(21.2)] == [3]
    t.set_known_ids([1, 2])
    assert t.silent(21.3) == []


def test_without_silent_hold_a_silent_peer_is_gone() -> None:
    t = table(peer_timeout=0.5)  # the ground station's table: silent_hold 0
    t.offer_payload(key(3), encode_pose(pose_at(3, 40, (4.0, 0.0, 10.0))), 10.0, WALL)
    assert t.silent(10.6) == [] and t.positions(10.6)[0] == ()


def test_liveliness_gone_forgets_at_once() -> None:
    t = table()
    t.liveliness(4, True)
    t.offer_payload(key(4), encode_pose(pose_at(4, 1, (0.0, 5.0, 10.0))), 10.0, WALL)
    assert t.alive == {4}
    t.liveliness(4, False)
    assert t.current(10.0) == [] and t.alive == set()


@pytest.mark.parametrize(
    ("k", "payload", "reason"),
    [
        (key(2), b"garbage", "undecodable"),
        (key(2), GOOD.replace(f'"v":{SCHEMA_VERSION}'.encode(), b'"v":9'), "wrong_version"),
        (key(2), json.dumps({**json.loads(GOOD), "lat": 99}).encode(), "invalid"),
        (key(2), GOOD.replace(b'"seq":0', b'"seq":NaN'), "non_finite"),
        (key(3), encode_pose(pose_at(2, 0, (0, 0, 10))), "invalid"),  # body id != key id
        (key("x"), encode_pose(pose_at(2, 0, (0, 0, 10))), "invalid"),
        (key(9), encode_pose(pose_at(9, 0, (0, 0, 10))), "unknown_id"),
        (key(1), encode_pose(pose_at(1, 0, (0, 0, 10))), "duplicate_id"),
        (key(2), encode_pose(pose_at(2, 0, (0, 0, 10), stamp=WALL - 60.0)), "stale"),
    ],
)
def test_bad_poses_are_dropped_and_counted(k: str, payload: bytes, reason: str) -> None:
    t = table()
    assert t.offer_payload(k, payload, 10.0, WALL) is None
    assert t.dropped == {reason: 1}
    assert t.current(10.0) == []


def test_older_sequence_is_dropped_and_does_not_move_the_peer() -> None:
    t = table()
    t.offer_payload(key(2), encode_pose(pose_at(2, 5, (1.0, 0.0, 10.0))), 10.0, WALL)
    for seq in (5, 4):
        old = encode_pose(pose_at(2, seq, (99.0, 0.0, 10.0)))
        assert t.offer_payload(key(2), old, 10.1, WALL) is None
    assert t.dropped == {"out_of_order": 2}
    assert t.latest(2).position[0] == pytest.approx(1.0, abs=1e-3)  # type: ignore[union-attr]
    assert t.offer_payload(key(2), encode_pose(pose_at(2, 6, (2.0, 0.0, 10.0))), 10.2, WALL)


def test_new_mission_narrows_known_ids() -> None:
    t = table()
    t.offer_payload(key(5), encode_pose(pose_at(5, 0, (0.0, 0.0, 10.0))), 10.0, WALL)
    t.set_known_ids(range(1, 4))
    assert t.current(10.0) == []
    assert t.offer_payload(key(5), encode_pose(pose_at(5, 1, (0.0, 0.0, 10.0))), 10.0, WALL) is None
    assert t.dropped == {"unknown_id": 1}
