"""Decoding the messages' JSON (`fadar.messages`), with strict validation on receipt.

Every payload is one JSON object with a schema version `v` (= `SCHEMA_VERSION`). Decoding
checks the size, the JSON, the version, that every field is present with the right type,
in range and finite, that no text has a control character (`textsafe.first_unsafe`: a
terminal would obey it), and that no unknown field is there; any failure raises one
`MessageError(reason, detail)` so the receiver can drop the message and count it by
`reason` (one of `REASONS`). Encoding refuses non-finite numbers too, and shows a status's
control characters as escapes (`fadar.messages`' encoders), so nothing we send can be
rejected for either. Units and frames: `fadar.messages`.
"""

from __future__ import annotations

import functools
import json
import math
from typing import Literal, TypeGuard

from visswarm_fly.fadar.field_reader import IDENT, FieldReader, check_number
from visswarm_fly.fadar.messages import (
    ACK_TEXT_LIMITS,
    FLIGHT_STATES,
    MAX_COORD,
    MAX_ICAO,
    MAX_ID,
    MAX_MESSAGE_BYTES,
    MAX_OUTSIDERS_SEEN,
    ORDER_KEYS,
    SCHEMA_VERSION,
    STATUS_TEXT_LIMITS,
    Ack,
    Command,
    CommandKind,
    MessageError,
    OutsiderSeen,
    Pose,
    Status,
    mission_text_hash,
)
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.orders import order_of

_MAX_SEQ = 2**53  # exact in a JSON number everywhere
_MAX_COORD = MAX_COORD  # m, local ENU: 100 km is far beyond any field
_MAX_SPEED = 100.0  # m/s
# Fields each command kind needs (required) and may carry (optional); all others must be absent.
_KIND_FIELDS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "takeoff": (frozenset({"altitude"}), frozenset()),
    "goto": (frozenset({"position"}), frozenset()),
    "swarm": (frozenset({"on"}), frozenset()),
    "target": (frozenset(), frozenset({"position", "here"})),  # exactly one of the two
    "direction": (frozenset({"direction"}), frozenset()),
    "speed": (frozenset({"on"}), frozenset({"speed"})),
    "mission": (frozenset({"mission_yaml", "mission_hash"}), frozenset()),
    **{
        k: (frozenset(), frozenset())
        for k in ("release", "land", "hold", "abort", "heartbeat", "resume")
    },
}


# ---------------------------------------------------------------------------- decode


def _reject_constant(name: str) -> float:
    raise MessageError("non_finite", f"{name} in payload")


# `json.loads(payload, parse_constant=_reject_constant)` builds this decoder anew each time
_DECODER = json.JSONDecoder(parse_constant=_reject_constant)


def _json_loads(payload: bytes | bytearray | str) -> JsonValue:
    """`json.loads(payload, parse_constant=_reject_constant)`, step by step, on `_DECODER`."""
    if isinstance(payload, str):
        if payload.startswith("\ufeff"):
            raise json.JSONDecodeError(
                "Unexpected UTF-8 BOM (decode using utf-8-sig)", payload, 0
            )
        return _DECODER.decode(payload)
    if not isinstance(payload, bytes | bytearray):
        raise TypeError(
            f"the JSON object must be str, bytes or bytearray, not {payload.__class__.__name__}"
        )
    return _DECODER.decode(payload.decode(json.detect_encoding(payload), "surrogatepass"))


def _load(payload: bytes | bytearray | str) -> JsonObject:
    if len(payload) > MAX_MESSAGE_BYTES:
        raise MessageError("undecodable", f"{len(payload)} bytes > {MAX_MESSAGE_BYTES}")
    try:
        data = _json_loads(payload)
    except MessageError:
        raise
    except (ValueError, UnicodeDecodeError, RecursionError) as error:
        raise MessageError("undecodable", str(error)[:80]) from error
    if not isinstance(data, dict):
        raise MessageError("invalid", "payload is not a JSON object")
    if "v" not in data:
        raise MessageError("wrong_version", "no schema version 'v'")
    if type(data["v"]) is not int or data["v"] != SCHEMA_VERSION:
        raise MessageError("wrong_version", f"v={data['v']!r}, expected {SCHEMA_VERSION}")
    return data


def decode_pose(payload: bytes | bytearray | str) -> Pose:
    """A pose from its payload (MessageError: why not). Decoding is pure and a `Pose`
    immutable, so the same bytes decode once (every receiver in one process shares it: a
    rehearsal's nodes, the ground station's link and table)."""
    if isinstance(payload, bytes) and len(payload) <= MAX_MESSAGE_BYTES:
        return _decode_pose_once(payload)
    return _decode_pose(payload)


@functools.lru_cache(maxsize=512)
def _decode_pose_once(payload: bytes) -> Pose:
    return _decode_pose(payload)


def _decode_pose(payload: bytes | bytearray | str) -> Pose:
    r = FieldReader(_load(payload), "pose")
    pose = Pose(
        id=r.integer("id", 1, MAX_ID),
        seq=r.integer("seq", 0, _MAX_SEQ),
        stamp=r.number("stamp", 0.0, 1.0e11),
        lat=r.number("lat", -90.0, 90.0),
        lon=r.number("lon", -180.0, 180.0),
        alt=r.number("alt", -1000.0, 20000.0),
        vel_ned=r.vec3("vel_ned", _MAX_SPEED),
        fix_type=r.integer("fix_type", 0, 8),
        state=r.text("state", 16),
    )
    r.finish()
    if pose.state not in FLIGHT_STATES:
        raise MessageError("invalid", f"pose.state {pose.state!r} unknown"[:80])
    return pose


def decode_command(payload: bytes | bytearray | str) -> Command:
    r = FieldReader(_load(payload), "command")
    kind = r.text("kind", 16)
    if not _is_command_kind(kind):
        raise MessageError("invalid", f"command.kind {kind!r} unknown"[:80])
    raw_target = r.data.get("target")
    target: int | Literal["all"]
    if raw_target == "all":
        r.used.add("target")
        target = "all"
    else:
        target = r.integer("target", 1, MAX_ID)
    required, optional = _KIND_FIELDS[kind]
    for key in ORDER_KEYS:
        present = r.data.get(key) is not None
        if key in required and not present:
            raise MessageError("invalid", f"command.{key} missing for kind {kind}")
        if present and key not in required | optional:
            raise MessageError("invalid", f"command.{key} not allowed for kind {kind}")
    seq = r.integer("seq", 0, _MAX_SEQ)
    stamp = r.number("stamp", 0.0, 1.0e11)
    sender = r.text("sender", 32, ident=True)
    altitude = r.number("altitude", 0.5, 1000.0, optional=True)
    position = r.vec3("position", _MAX_COORD, optional=True)
    direction = r.vec3("direction", 1.01, optional=True)
    on = r.boolean("on", optional=True)
    speed = r.number("speed", 0.0, _MAX_SPEED, optional=True)
    mission_yaml = r.text("mission_yaml", MAX_MESSAGE_BYTES, optional=True, document=True)
    mission_hash = r.text("mission_hash", 64, optional=True)
    here = r.boolean("here", optional=True)
    at = r.number("at", 0.0, 1.0e11, optional=True)
    r.finish()
    if kind == "target" and (position is None) == (here is None):
        raise MessageError("invalid", "command target needs exactly one of position and here")
    if here is False:
        raise MessageError("invalid", "command.here is true or absent")
    if direction is not None and abs(math.hypot(*direction) - 1.0) > 1e-3:
        raise MessageError("invalid", "command.direction is not a unit vector")
    if mission_yaml is not None and mission_hash != mission_text_hash(mission_yaml):
        raise MessageError("invalid", "command.mission_hash does not match mission_yaml")
    order = order_of(
        kind, altitude=altitude, position=position, direction=direction, on=on, speed=speed,
        mission_yaml=mission_yaml, mission_hash=mission_hash, here=here,
    )
    return Command(seq=seq, stamp=stamp, sender=sender, target=target, order=order, at=at)


def _is_command_kind(kind: str) -> TypeGuard[CommandKind]:
    return kind in _KIND_FIELDS


def _ages(mapping: JsonObject, name: str, lowest: float) -> dict[int, float]:
    """A status's id -> seconds mapping (`neighbours`, `pose_ages`), validated."""
    ages: dict[int, float] = {}
    for key, age in mapping.items():
        if not key.isdigit() or not 1 <= int(key) <= MAX_ID:
            raise MessageError("invalid", f"status.{name} id {key!r} is not 1..255"[:80])
        ages[int(key)] = check_number(
            age, lowest, 1.0e9, lambda p: MessageError("invalid", f"status.{name} {p}")
        )
    return ages


def _outsiders(value: JsonValue) -> tuple[OutsiderSeen, ...]:
    """A status's `outsiders` ([[id, x, y, z, distance], ...]; None: none), validated."""
    if value is None:
        return ()

    def fail(problem: str) -> MessageError:
        return MessageError("invalid", f"status.outsiders {problem}"[:120])

    if not isinstance(value, list) or len(value) > MAX_OUTSIDERS_SEEN:
        raise fail(f"is not a list of at most {MAX_OUTSIDERS_SEEN} entries")
    seen: list[OutsiderSeen] = []
    for entry in value:
        if not isinstance(entry, list) or len(entry) != 5:
            raise fail("entry is not [id, x, y, z, distance]")
        icao = entry[0]
        if type(icao) is not int or not 0 <= icao <= MAX_ICAO:
            raise fail(f"id {icao!r} is not an ICAO address 0..{MAX_ICAO}")
        x, y, z, d = (check_number(c, -_MAX_COORD, _MAX_COORD, fail) for c in entry[1:])
        seen.append(OutsiderSeen(icao, (x, y, z), d))
    if len({o.id for o in seen}) != len(seen):
        raise fail("has an id twice")
    return tuple(seen)


def decode_status(payload: bytes | bytearray | str) -> Status:
    r = FieldReader(_load(payload), "status")
    neighbours = _ages(r.mapping("neighbours"), "neighbours", 0.0)
    pose_ages: dict[int, float] | None = None
    if r.data.get("pose_ages") is not None:
        pose_ages = _ages(r.mapping("pose_ages"), "pose_ages", -1.0e9)
    dropped: dict[str, int] = {}
    for key, count in r.mapping("dropped").items():
        if not IDENT.match(key) or type(count) is not int or not 0 <= count <= _MAX_SEQ:
            raise MessageError("invalid", f"status.dropped {key!r}: {count!r}"[:80])
        dropped[key] = count
    ack_data = r.mapping("ack")
    ack = None
    if ack_data:
        a = FieldReader({"v": SCHEMA_VERSION, **ack_data}, "status.ack")
        ack = Ack(
            seq=a.integer("seq", 0, _MAX_SEQ),
            accepted=a.boolean("accepted"),
            reason=a.text("reason", ACK_TEXT_LIMITS["reason"], optional=True) or "",
            kind=a.text("kind", ACK_TEXT_LIMITS["kind"], optional=True) or "",
        )
        a.finish()
    status = Status(
        id=r.integer("id", 1, MAX_ID),
        seq=r.integer("seq", 0, _MAX_SEQ),
        stamp=r.number("stamp", 0.0, 1.0e11),
        state=r.text("state", 32, ident=True),
        flight_mode=r.text("flight_mode", STATUS_TEXT_LIMITS["flight_mode"], optional=True) or "",
        armed=bool(r.boolean("armed", optional=True)),
        in_air=bool(r.boolean("in_air", optional=True)),
        swarm_on=bool(r.boolean("swarm_on", optional=True)),
        target=r.vec3("target", _MAX_COORD, optional=True),
        position=r.vec3("position", _MAX_COORD, optional=True),
        velocity=r.vec3("velocity", _MAX_SPEED, optional=True),
        neighbours=neighbours,
        loop_period=r.number("loop_period", 0.0, 60.0, optional=True),
        loop_jitter=r.number("loop_jitter", 0.0, 60.0, optional=True),
        dropped=dropped,
        last_error=r.text("last_error", STATUS_TEXT_LIMITS["last_error"], optional=True) or "",
        settings_hash=r.text(
            "settings_hash", STATUS_TEXT_LIMITS["settings_hash"], optional=True
        ) or "",
        ack=ack,
        battery=r.number("battery", 0.0, 100.0, optional=True),
        reason=r.text("reason", STATUS_TEXT_LIMITS["reason"], optional=True) or "",
        clock_offset=r.number("clock_offset", -1.0e9, 1.0e9, optional=True),
        clock_spread=r.number("clock_spread", 0.0, 1.0e9, optional=True),
        late_commands=r.integer("late_commands", 0, _MAX_SEQ, optional=True),
        command_delay=r.number("command_delay", -1.0e9, 1.0e9, optional=True),
        pose_ages=pose_ages,
        compromised=r.ids("compromised"),
        outsiders=_outsiders(r._get("outsiders", optional=True)),
    )
    r.finish()
    return status
