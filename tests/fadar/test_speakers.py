"""A stolen key in use: two live speakers for one id are found, a restart is not one, and
every position heard for the id is drawn while it lasts."""

from __future__ import annotations

import numpy as np

from tests.fadar.test_neighbour_table import ORIGIN, WALL, pose_at
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.fadar.speakers import HOLD_S, MAX_ORIGINS, SpeakerWatch

REAL, PHANTOM = b"agent-2|boot-a", b"agent-2|boot-b"


def table() -> NeighbourTable:
    return NeighbourTable(ORIGIN, known_ids=range(1, 6), own_id=1, peer_timeout=0.5)


def test_two_boots_speaking_at_once_are_found_within_a_second() -> None:
    t = table()
    found_at = None
    for k in range(20):  # 10 Hz each, the phantom joining at 0.5 s, 50 ms off the real one
        now = 100.0 + 0.1 * k
        t.offer(pose_at(2, k, (0.0, 0.0, 10.0), stamp=WALL + 0.1 * k), now, WALL + 0.1 * k, REAL)
        if k >= 5:
            stamp = WALL + 0.1 * k + 0.05
            phantom = pose_at(2, k - 5, (20.0, 0.0, 10.0), stamp=stamp)
            t.offer(phantom, now + 0.05, stamp, PHANTOM)
        if found_at is None and t.speakers.compromised(now + 0.05):
            found_at = now + 0.05
    assert found_at is not None and found_at - 100.55 < 1.0
    assert t.speakers.compromised(102.0) == (2,)
    # both are drawn: the real agent where it is, the phantom where it says it is
    ids, positions = t.positions(102.0)
    assert ids == (2, 2)
    assert sorted(np.round(positions[:, 0], 1)) == [0.0, 20.0]


def test_a_restart_is_not_a_second_speaker_whatever_the_delivery_order() -> None:
    t = table()
    for k in range(5):  # the old boot, until it dies at stamp WALL + 0.4
        stamp = WALL + 0.1 * k
        t.offer(pose_at(2, k, (0.0, 0.0, 10.0), stamp=stamp), 100.0 + 0.1 * k, stamp, REAL)
    # the new boot speaks from WALL + 2 s; the old boot's last pose arrives late, after it
    t.offer(pose_at(2, 0, (0.5, 0.0, 10.0), stamp=WALL + 2.0), 102.0, WALL + 2.0, PHANTOM)
    t.offer(pose_at(2, 5, (0.0, 0.0, 10.0), stamp=WALL + 0.45), 102.01, WALL + 2.0, REAL)
    for k in range(1, 10):
        stamp = WALL + 2.0 + 0.1 * k
        t.offer(pose_at(2, k, (0.5, 0.0, 10.0), stamp=stamp), 100.0 + stamp - WALL, stamp,
                PHANTOM)
    assert t.speakers.compromised(103.0) == ()
    ids, _ = t.positions(103.0)
    assert ids == (2,)


def test_the_report_lasts_its_hold_then_one_speaker_is_drawn_again() -> None:
    w = SpeakerWatch()
    assert not w.heard(2, REAL, WALL, 100.0)
    assert w.heard(2, PHANTOM, WALL, 100.05)  # newly found
    assert not w.heard(2, REAL, WALL + 0.1, 100.1)  # still, not new
    assert w.compromised(100.1 + HOLD_S - 0.01) == (2,)
    assert w.compromised(100.1 + HOLD_S + 0.01) == ()
    assert w.compromised_since(2, 100.2) == 100.05


def test_plain_mode_has_no_speakers_to_tell_apart() -> None:
    t = table()
    for k in range(10):
        t.offer(pose_at(2, 2 * k, (0.0, 0.0, 10.0)), 100.0 + 0.1 * k, WALL)
        t.offer(pose_at(2, 2 * k + 1, (20.0, 0.0, 10.0)), 100.05 + 0.1 * k, WALL)
    assert t.speakers.compromised(101.0) == ()
    assert t.positions(101.0)[0] == (2,)


def test_a_phantom_making_new_boots_is_kept_bounded() -> None:
    w = SpeakerWatch()
    for k in range(100):  # the real agent at 10 Hz, a phantom in a new boot every pose
        w.heard(2, REAL, WALL + 0.1 * k, 100.0 + 0.1 * k)
        w.heard(2, f"agent-2|boot-{k}".encode(), WALL + 0.1 * k, 100.05 + 0.1 * k)
    assert len(w._speaking[2]) <= MAX_ORIGINS and REAL in w._speaking[2]
    assert w.compromised(110.0) == (2,)


def test_the_report_travels_in_a_status_and_lands_in_the_record_once() -> None:
    from visswarm_fly.fadar.message_decoding import decode_status
    from visswarm_fly.fadar.messages import Status, encode_status
    from visswarm_fly.ground.record import FlightRecord
    from visswarm_fly.ground.status_table import agent_row

    status = Status(id=1, seq=3, stamp=WALL, state="swarm", compromised=(2,))
    assert decode_status(encode_status(status)).compromised == (2,)
    record = FlightRecord()
    lines = record.status(status, 12.0, "mission")
    assert len(lines) == 1 and "heard by agent-1" in lines[0]
    assert "keys revoke DIR --ids 2" in lines[0]
    assert record.status(status, 12.5, "mission") == []  # once per agent
    assert record.key_in_use_twice((2,), "ground", 13.0, WALL, "mission") == []
    assert [e.kind for e in record.entries] == ["key_in_use_twice"]
    assert record.entries[0].target == 2 and record.compromised == {2: "agent-1"}
    row = agent_row(2, Status(id=2, seq=1, stamp=WALL, state="hold"), None, 0.1, True)
    assert "KEY IN USE TWICE: keys revoke DIR --ids 2" in row


def test_a_status_with_bad_ids_is_refused() -> None:
    import json

    import pytest

    from visswarm_fly.fadar.message_decoding import decode_status
    from visswarm_fly.fadar.messages import MessageError, Status, encode_status

    good = json.loads(encode_status(Status(id=1, seq=3, stamp=WALL, state="swarm")))
    for bad in ([0], [256], [2, 2], ["2"], [{}], list(range(1, 70)), "2"):
        with pytest.raises(MessageError) as refused:
            decode_status(json.dumps({**good, "compromised": bad}).encode())
        assert refused.value.reason == "invalid", bad
