"""Message schemas: round trips, and every rejection reason the receivers count."""

from __future__ import annotations

import json
from typing import Any

import pytest

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.message_decoding import decode_command, decode_pose, decode_status
from visswarm_fly.fadar.messages import (
    COMMAND_KINDS,
    MAX_MESSAGE_BYTES,
    SCHEMA_VERSION,
    Ack,
    Command,
    MessageError,
    Pose,
    Status,
    encode_command,
    encode_pose,
    encode_status,
    mission_text_hash,
)
from visswarm_fly.orders import Speed, Target, order_of

POSE = Pose(id=3, seq=17, stamp=1.7e9, lat=50.0764, lon=14.418, alt=310.5,
            vel_ned=(1.0, -0.5, 0.25), fix_type=6)


def _pose_dict(**changes: object) -> bytes:
    data = json.loads(encode_pose(POSE))
    data.update(changes)
    return json.dumps(data).encode()


def _reason(call: object, payload: bytes | str) -> str:
    with pytest.raises(MessageError) as info:
        call(payload)  # type: ignore[operator]
    return info.value.reason


def test_pose_round_trip_and_schema_version() -> None:
    raw = encode_pose(POSE)
    assert json.loads(raw)["v"] == SCHEMA_VERSION
    assert decode_pose(raw) == POSE


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"\xff\xfe not json", "undecodable"),
        (b"{", "undecodable"),
        (b" " * (MAX_MESSAGE_BYTES + 1), "undecodable"),
        (b"[1, 2, 3]", "invalid"),
        (_pose_dict(v=SCHEMA_VERSION + 1), "wrong_version"),
        (_pose_dict(v=1), "wrong_version"),  # before poses carried the sender's state
        (_pose_dict(v=str(SCHEMA_VERSION)), "wrong_version"),
        (json.dumps({"id": 1}).encode(), "wrong_version"),
        (_pose_dict(lat=91.0), "invalid"),
        (_pose_dict(id=0), "invalid"),
        (_pose_dict(id=True), "invalid"),
        (_pose_dict(seq=-1), "invalid"),
        (_pose_dict(seq=1.5), "invalid"),
        (_pose_dict(lat="50"), "invalid"),
        (_pose_dict(vel_ned=[1.0, 2.0]), "invalid"),
        (_pose_dict(extra=1), "invalid"),
        (_pose_dict(fix_type=None), "invalid"),
        (_pose_dict(state=None), "invalid"),
        (_pose_dict(state="flying"), "invalid"),
        (_pose_dict(state=3), "invalid"),
        (encode_pose(POSE).replace(b'"lat":50.0764', b'"lat":NaN'), "non_finite"),
        (encode_pose(POSE).replace(b"1.0,-0.5", b"Infinity,-0.5"), "non_finite"),
        (encode_pose(POSE).replace(b"310.5", b"1e999"), "non_finite"),
    ],
)
def test_pose_rejections(payload: bytes, reason: str) -> None:
    assert _reason(decode_pose, payload) == reason


def test_encoding_refuses_non_finite() -> None:
    bad = Pose(id=1, seq=0, stamp=1.0, lat=float("nan"), lon=0.0, alt=0.0, vel_ned=(0, 0, 0))
    with pytest.raises(MessageError) as info:
        encode_pose(bad)
    assert info.value.reason == "non_finite"


def _command(kind: str, **fields: Any) -> Command:
    return Command(seq=5, stamp=1.7e9, sender="ground", target="all",
                   order=order_of(kind, **fields))


EXAMPLES = {
    "takeoff": {"altitude": 10.0},
    "goto": {"position": (1.0, 2.0, 10.0)},
    "swarm": {"on": True},
    "target": {"position": (60.0, 0.0, 10.0)},
    "direction": {"direction": (0.6, 0.8, 0.0)},
    "speed": {"on": True, "speed": 2.0},
    "mission": {"mission_yaml": "name: x\n", "mission_hash": mission_text_hash("name: x\n")},
}


@pytest.mark.parametrize("kind", COMMAND_KINDS)
def test_every_command_kind_round_trips(kind: str) -> None:
    command = _command(kind, **EXAMPLES.get(kind, {}))
    assert decode_command(encode_command(command)) == command
    fields = EXAMPLES.get(kind, {})
    single = Command(seq=1, stamp=1.0, sender="ground", target=4, order=order_of(kind, **fields))
    assert decode_command(encode_command(single)).target == 4


def test_speed_without_target_speed_is_fine() -> None:
    command = _command("speed", on=False)
    assert decode_command(encode_command(command)).order == Speed(on=False)


def _cmd_dict(base: str, **changes: object) -> bytes:
    data = json.loads(encode_command(_command(base, **EXAMPLES.get(base, {}))))
    data.update(changes)
    return json.dumps({k: v for k, v in data.items() if v is not None}).encode()


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (_cmd_dict("land", kind="explode"), "invalid"),
        (_cmd_dict("takeoff", altitude=None), "invalid"),  # required field missing
        (_cmd_dict("land", altitude=5.0), "invalid"),  # field not allowed for the kind
        (_cmd_dict("takeoff", altitude=0.0), "invalid"),
        (_cmd_dict("direction", direction=[1.0, 1.0, 0.0]), "invalid"),  # not unit
        (_cmd_dict("mission", mission_hash="0" * 64), "invalid"),
        (_cmd_dict("land", target="some"), "invalid"),
        (_cmd_dict("land", target=256), "invalid"),
        (_cmd_dict("land", sender="ground station!"), "invalid"),
        (_cmd_dict("swarm", on=1), "invalid"),
        (_cmd_dict("land", v=0), "wrong_version"),
        (_cmd_dict("target").replace(b"60.0", b"NaN"), "non_finite"),
    ],
)
def test_command_rejections(payload: bytes, reason: str) -> None:
    assert _reason(decode_command, payload) == reason


STATUS = Status(
    id=2, seq=9, stamp=1.7e9, state="swarm", flight_mode="OFFBOARD", armed=True, in_air=True,
    swarm_on=True, target=(60.0, 0.0, 10.0), position=(1.0, 2.0, 10.0), velocity=(0.5, 0.0, 0.0),
    neighbours={1: 0.05, 3: 0.12}, loop_period=0.0333, loop_jitter=0.001,
    dropped={"non_finite": 2, "unknown_id": 1}, last_error="", settings_hash="abc123",
    ack=Ack(seq=5, accepted=False, reason="not in the air", kind="swarm"), battery=87.5,
)


def test_status_round_trip() -> None:
    assert decode_status(encode_status(STATUS)) == STATUS
    minimal = Status(id=1, seq=0, stamp=1.0, state="idle")
    assert decode_status(encode_status(minimal)) == minimal


def _status_dict(**changes: object) -> bytes:
    data = json.loads(encode_status(STATUS))
    data.update(changes)
    return json.dumps(data).encode()


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (_status_dict(state="not a state"), "invalid"),
        (_status_dict(neighbours={"x": 0.1}), "invalid"),
        (_status_dict(neighbours={"3": -1.0}), "invalid"),
        (_status_dict(dropped={"invalid": -1}), "invalid"),
        (_status_dict(ack={"seq": 1}), "invalid"),
        (_status_dict(battery=120.0), "invalid"),
        (_status_dict(armed="yes"), "invalid"),
        (encode_status(STATUS).replace(b"0.0333", b"-Infinity"), "non_finite"),
    ],
)
def test_status_rejections(payload: bytes, reason: str) -> None:
    assert _reason(decode_status, payload) == reason


def test_keys_and_ids_parsed_back() -> None:
    assert keys.pose_key("visswarm", 3) == "visswarm/visswarm/pose/3"
    assert keys.cmd_key("blue", "all") == "visswarm/blue/cmd/all"
    assert keys.cmd_key("blue", 7) == "visswarm/blue/cmd/7"
    assert keys.status_key("blue", 7) == "visswarm/blue/status/7"
    assert keys.alive_all("blue") == "visswarm/blue/alive/*"
    assert keys.mission_key("blue") == "visswarm/blue/mission"
    assert keys.id_from_key("visswarm/blue/pose/12", "pose", "blue") == 12
    bad_keys = (
        "visswarm/blue/pose/0",
        "visswarm/blue/pose/x",
        "visswarm/blue/status/3",
        "visswarm/red/pose/3",
        "visswarm/blue/pose/3/x",
        "visswarm/blue/pose/256",
    )
    for bad in bad_keys:
        with pytest.raises(ValueError):
            keys.id_from_key(bad, "pose", "blue")
    with pytest.raises(ValueError):
        keys.pose_key("has/slash", 1)


def test_a_target_here_goes_on_the_wire_and_needs_exactly_one_of_position_and_here() -> None:
    here = Command(seq=1, stamp=1.0, sender="ground", target=2, order=Target(here=True))
    assert decode_command(encode_command(here)) == here
    for fields, problem in (({}, "exactly one"), ({"here": True, "position": [1, 2, 3]},
                            "exactly one"), ({"here": False}, "true or absent")):
        body = {"v": SCHEMA_VERSION, "seq": 1, "stamp": 1.0, "sender": "g", "target": 2,
                "kind": "target", **fields}
        with pytest.raises(MessageError, match=problem) as caught:
            decode_command(json.dumps(body).encode())
        assert caught.value.reason == "invalid"
    with pytest.raises(MessageError, match="here not allowed"):
        body = {"v": SCHEMA_VERSION, "seq": 1, "stamp": 1.0, "sender": "g", "target": 2,
                "kind": "goto", "position": [1, 2, 3], "here": True}
        decode_command(json.dumps(body).encode())


JSON_CASES = [b'{"a": 1}', '{"a": 1}', "\ufeff{}", b"\xef\xbb\xbf{}", b'{"a": NaN}']
JSON_CASES += ["[-Infinity]", b'{"a":', b"\xff\xfe{\x00}\x00", bytearray(b"[1]"), b"\x80", ""]


@pytest.mark.parametrize("payload", [*JSON_CASES, 7, None])
def test_the_json_of_every_payload_is_json_loads(payload: object) -> None:
    """The decoders' one JSON decoder reads what `json.loads(..., parse_constant=...)`
    reads, and refuses what it refuses, with the same error."""
    from visswarm_fly.fadar.message_decoding import _json_loads, _reject_constant

    def outcome(read: object) -> tuple[str, object]:
        try:
            return "ok", read(payload)  # type: ignore[operator]
        except Exception as error:
            return type(error).__name__, str(error)

    assert outcome(_json_loads) == outcome(
        lambda p: json.loads(p, parse_constant=_reject_constant)  # type: ignore[arg-type]
    )
