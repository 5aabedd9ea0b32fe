"""A status's `outsiders`: the outsiders the agent draws, on the wire and back."""

from __future__ import annotations

import asyncio
import json

import pytest

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import (
    MAX_COORD,
    MAX_ICAO,
    MAX_OUTSIDERS_SEEN,
    MessageError,
    OutsiderSeen,
    Status,
    encode_status,
)
from visswarm_fly.mission.loader import parse_mission

SEEN = (OutsiderSeen(0xABC123, (12.5, -3.25, 15.0), 4.125),
        OutsiderSeen(101, (-40.0, 0.0, 14.5), 30.0))


def status(**fields: object) -> Status:
    return Status(id=2, seq=7, stamp=1.7e9, state="swarm", **fields)  # type: ignore[arg-type]


def test_round_trip_and_the_wire_form() -> None:
    s = status(outsiders=SEEN)
    body = json.loads(encode_status(s))
    assert body["outsiders"] == [[0xABC123, 12.5, -3.25, 15.0, 4.125],
                                 [101, -40.0, 0.0, 14.5, 30.0]]
    back = decode_status(encode_status(s))
    assert back == s and back.outsiders == SEEN
    assert isinstance(back.outsiders[0], OutsiderSeen) and back.outsiders[0].distance == 4.125


def test_without_outsiders_the_payload_is_what_it_was() -> None:
    plain = status(position=(1.0, 2.0, 10.0), neighbours={3: 0.1}, compromised=(4,))
    payload = encode_status(plain)
    assert b"outsiders" not in payload
    # the same bytes as a status built before the field existed: every other key in order
    body = json.loads(payload)
    assert list(body)[-1] == "compromised"
    assert payload == json.dumps(body, separators=(",", ":")).encode()
    assert decode_status(payload).outsiders == ()


def test_bounds_are_accepted() -> None:
    edge = tuple(OutsiderSeen(k, (MAX_COORD, -MAX_COORD, 0.0), -MAX_COORD if k else MAX_COORD)
                 for k in (0, MAX_ICAO))
    full = tuple(OutsiderSeen(k + 1, (0.0, 0.0, 10.0), float(k)) for k in range(MAX_OUTSIDERS_SEEN))
    for seen in (edge, full):
        assert decode_status(encode_status(status(outsiders=seen))).outsiders == seen


GOOD = [101, 1.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize(
    "outsiders",
    [
        "near",  # not a list
        [GOOD[:4]],  # an entry of four
        [[*GOOD, 0.0]],  # of six
        [{"id": 101}],  # not a list
        [[-1, 1.0, 2.0, 3.0, 4.0]],  # id below 0
        [[MAX_ICAO + 1, 1.0, 2.0, 3.0, 4.0]],  # beyond 24 bits
        [[101.0, 1.0, 2.0, 3.0, 4.0]],  # id not an integer
        [[True, 1.0, 2.0, 3.0, 4.0]],  # nor a boolean
        [[101, "1", 2.0, 3.0, 4.0]],  # a coordinate not a number
        [[101, 2 * MAX_COORD, 2.0, 3.0, 4.0]],  # out of bounds
        [[101, 1.0, 2.0, 3.0, -2 * MAX_COORD]],  # distance out of bounds
        [GOOD, GOOD],  # an id twice
        [[k, 0.0, 0.0, 0.0, 1.0] for k in range(1, MAX_OUTSIDERS_SEEN + 2)],  # too many
    ],
)
def test_malformed_outsiders_are_invalid(outsiders: object) -> None:
    body = json.loads(encode_status(status()))
    with pytest.raises(MessageError) as info:
        decode_status(json.dumps({**body, "outsiders": outsiders}))
    assert info.value.reason == "invalid"


def test_a_non_finite_distance_is_non_finite() -> None:
    text = encode_status(status(outsiders=SEEN)).decode().replace("4.125", "NaN")
    with pytest.raises(MessageError) as info:
        decode_status(text)
    assert info.value.reason == "non_finite"


def test_the_ground_drops_and_counts_a_malformed_one() -> None:
    from visswarm_fly.ground.link import GroundLink

    mission = parse_mission({"name": "t", "swarm": {"agents": 2, "start": {
        "positions": [[0, 0, 10], [6, 0, 10]]}}}, "t.yaml")
    loop = asyncio.new_event_loop()
    try:
        link = GroundLink(None, "t", mission, loop)
        key = keys.status_key("t", 2)
        body = json.loads(encode_status(status(outsiders=SEEN)))
        link._on_status(key, json.dumps({**body, "outsiders": [[101, 1.0]]}).encode(), 10.0)
        assert dict(link.dropped) == {"invalid": 1} and 2 not in link.statuses
        link._on_status(key, encode_status(status(outsiders=SEEN)), 10.1)
        assert link.statuses[2].status.outsiders == SEEN
    finally:
        loop.close()
