"""The Zenoh payloads: frozen dataclasses, their limits, the reasons a payload is dropped,
and their JSON encoding (one object with the schema version `v`; non-finite numbers are
refused and a status's control characters shown as escapes). Decoding, with strict
validation on receipt: `fadar.message_decoding`.

Units and frames: stamps are unix time (s); lat/lon in degrees (WGS-84), alt in metres
above mean sea level; `vel_ned` in m/s north-east-down (as MAVLink reports it); every
`position`/`velocity`/`target`/`direction` in a `Command` or `Status` is local ENU about
the mission origin (m, m/s).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

from visswarm_fly.orders import COMMAND_KINDS as COMMAND_KINDS
from visswarm_fly.orders import CommandKind as CommandKind
from visswarm_fly.orders import Order, order_fields
from visswarm_fly.textsafe import printable

# 2: Pose carries the sender's flight `state`; Status its `reason`; Command kind "resume".
# Optional fields added within version 2 (Status `clock_offset`, `clock_spread`,
# `late_commands`, `command_delay`, `pose_ages`, `outsiders`; Command `at`, `here`) are left
# out of the payload when unset, so a message that does not use them is byte for byte what
# it was; a receiver of this release reads both.
SCHEMA_VERSION = 2
MAX_MESSAGE_BYTES = 256 * 1024  # a mission hand-out carries a whole YAML file
MAX_ID = 255  # MAVLink system ids
MAX_COORD = 1.0e5  # m: every ENU coordinate (and a status's outsider distance) within ±this
MAX_OUTSIDERS_SEEN = 8  # a status's `outsiders`: the nearest ones drawn
MAX_ICAO = 2**24 - 1  # an outsider's id: a 24-bit ICAO address

REASONS = (
    "undecodable",  # not UTF-8 JSON, or too large
    "invalid",  # a field missing, unknown, of the wrong type, out of range, or control characters
    "non_finite",  # NaN or infinity anywhere
    "wrong_version",  # schema version is not ours
    "unknown_id",  # an agent id that is not in the mission
    "duplicate_id",  # our own id, put by another process
    "out_of_order",  # sequence number not newer than the last one seen
    "stale",  # stamp too old to use (or, in an envelope, outside the stamp window)
    "overflow",  # the receiver's queue was full
    # the signed envelope's (security/envelope.py; secure mode only)
    "bad_signature",  # the signature does not verify: tampered, or not the signer's key
    "unknown_signer",  # a signer the keyring has no certificate for
    "wrong_signer",  # signed by another node than the one the key demands
    "replayed",  # this signer's boot and sequence number were accepted already
    "reflected",  # our own process's message (our signer and boot) put back to us
    "revoked",  # the signer's certificate is on the revocation list
    "expired",  # the signer's certificate is outside its validity period
)

Vec3 = tuple[float, float, float]

# The agent lifecycle's states (`decisions.lifecycle.State`), as a pose's `state` carries them.
FLIGHT_STATES = ("idle", "taking_off", "hold", "goto", "swarm", "landing", "failsafe")
# The states in which a peer is drawn in the observation (as in the simulator: not on the
# ground, not climbing, not landing; those fly straight up/down at their own position).
DRAWN_STATES = frozenset({"hold", "goto", "swarm", "failsafe"})

# A status's free text and its longest length (characters); the same for its ack's.
STATUS_TEXT_LIMITS = {"flight_mode": 32, "last_error": 400, "settings_hash": 64, "reason": 400}
ACK_TEXT_LIMITS = {"reason": 200, "kind": 16}


class MessageError(ValueError):
    """A payload we drop: `reason` is one of `REASONS` (the counter key), `detail` says why."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


# ---------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class Pose:
    """One agent's own position (FADAR), put at 10 Hz on pose/<id>."""

    id: int
    seq: int
    stamp: float  # unix s
    lat: float  # deg
    lon: float  # deg
    alt: float  # m AMSL
    vel_ned: Vec3  # m/s
    # MAVLink GPS_FIX_TYPE: 0 none, 1 no fix, 2 2D, 3 3D, 4 DGPS, 5 RTK float, 6 RTK fixed
    fix_type: int = 6
    # The sender's lifecycle state (one of FLIGHT_STATES): receivers draw it only in
    # DRAWN_STATES.
    state: str = "swarm"


@dataclass(frozen=True)
class Command:
    """A ground-station command on cmd/<id> or cmd/all (or the mission hand-out on mission):
    the envelope of one `order` (`visswarm_fly.orders`: its kind's fields and units).

    On the wire the order's kind and fields stand between `target` and `at`, in the order
    altitude, position, direction, on, speed, mission_yaml, mission_hash, here
    (`ORDER_KEYS`; the unset ones left out).
    """

    seq: int
    stamp: float  # unix s
    sender: str
    target: int | Literal["all"]
    order: Order
    # unix s on the swarm's clock: carry the command out then, not on arrival (synchronised
    # commands: the ground station's step commands); one that arrives later is carried out
    # at once and counted late. None: at once.
    at: float | None = None

    @property
    def kind(self) -> CommandKind:
        return self.order.kind


# Every order field a command's payload may carry, in the payload's key order.
ORDER_KEYS = (
    "altitude", "position", "direction", "on", "speed", "mission_yaml", "mission_hash", "here",
)


@dataclass(frozen=True)
class Ack:
    """The agent's answer to the last command it handled (`seq` and `kind` of that command).

    Heartbeats and repeated mission hand-outs with an unchanged hash are NOT acknowledged:
    they arrive every 0.5 s / 1 s and would overwrite the answer to a real command before
    the ground station sees it (status goes out at 2 Hz).
    """

    seq: int
    accepted: bool
    reason: str = ""
    kind: str = ""


class OutsiderSeen(NamedTuple):
    """An outsider an agent draws now: `id` its ICAO address (0..MAX_ICAO), `position` ENU m
    about the mission origin (latency-compensated, where it is drawn), `distance` m from
    the agent's centre to the outsider's sphere surface (negative inside)."""

    id: int
    position: Vec3
    distance: float


@dataclass(frozen=True)
class Status:
    """An agent's state, put at 2 Hz on status/<id>. Positions ENU about the origin (m, m/s)."""

    id: int
    seq: int
    stamp: float  # unix s
    state: str  # the agent's lifecycle state (an identifier such as "idle", "swarm")
    flight_mode: str = ""
    armed: bool = False
    in_air: bool = False
    swarm_on: bool = False
    target: Vec3 | None = None
    position: Vec3 | None = None
    velocity: Vec3 | None = None
    neighbours: Mapping[int, float] = field(default_factory=dict)  # id -> age of its pose, s
    loop_period: float | None = None  # s, mean control-loop period
    loop_jitter: float | None = None  # s, std of the period
    dropped: Mapping[str, int] = field(default_factory=dict)  # reason -> count
    last_error: str = ""
    settings_hash: str = ""
    ack: Ack | None = None
    battery: float | None = None  # % remaining, 0..100
    # Why the agent is in `state` when no command put it there ("autopilot link lost",
    # "no mission", "control loop stalled ..."); "" when a command did.
    reason: str = ""
    # The agent's clock (agent.clock): offset autopilot − host and its uncertainty, s
    # (None: no time from the autopilot yet).
    clock_offset: float | None = None
    clock_spread: float | None = None
    late_commands: int | None = None  # timed commands that arrived after their time
    # s, the largest recent delay of a command (its stamp to its arrival, heartbeats included)
    command_delay: float | None = None
    # id -> age of its latest pose from the sender's stamp, s (the swarm's clock): the whole
    # way from its autopilot to here. None: not reported.
    pose_ages: Mapping[int, float] | None = None
    # ids whose key this agent hears from two processes at once (fadar/speakers.py): a
    # stolen key in use, to be revoked
    compromised: tuple[int, ...] = ()
    # The outsiders this agent draws now, nearest first (at most MAX_OUTSIDERS_SEEN); on the
    # wire [[id, x, y, z, distance], ...], left out when empty.
    outsiders: tuple[OutsiderSeen, ...] = ()


def mission_text_hash(text: str) -> str:
    """SHA-256 (hex) of a mission file's text: what the mission hand-out carries."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# ---------------------------------------------------------------------------- encode


# `json.dumps(body, allow_nan=False, separators=(",", ":"))` builds this encoder anew each time
_ENCODER = json.JSONEncoder(allow_nan=False, separators=(",", ":"))


def _encode(fields: dict[str, object]) -> bytes:
    body = {"v": SCHEMA_VERSION, **{k: v for k, v in fields.items() if v is not None}}
    try:
        return _ENCODER.encode(body).encode("utf-8")
    except ValueError as error:
        raise MessageError("non_finite", f"cannot send: {error}") from error


def encode_pose(pose: Pose) -> bytes:
    return _encode({**vars(pose), "vel_ned": list(pose.vel_ned)})


def encode_command(command: Command) -> bytes:
    carried = order_fields(command.order)
    return _encode({
        "seq": command.seq, "stamp": command.stamp, "sender": command.sender,
        "target": command.target, "kind": command.kind,
        **{key: carried.get(key) for key in ORDER_KEYS}, "at": command.at,
    })


def _sendable(text: str, max_len: int) -> str:
    """`text` as a receiver accepts it: control characters as escapes (cut to `max_len`)."""
    shown = printable(text)
    return text if shown == text else shown[:max_len]


def encode_status(status: Status) -> bytes:
    fields = dict(vars(status))
    fields.update({k: _sendable(fields[k], n) for k, n in STATUS_TEXT_LIMITS.items()})
    fields["neighbours"] = {str(k): v for k, v in status.neighbours.items()}
    fields["dropped"] = dict(status.dropped)
    if status.pose_ages is not None:
        fields["pose_ages"] = {str(k): v for k, v in status.pose_ages.items()}
    fields["compromised"] = list(status.compromised)
    fields["outsiders"] = [[o.id, *o.position, o.distance] for o in status.outsiders] or None
    fields["ack"] = None
    if status.ack is not None:
        ack = dict(vars(status.ack))
        fields["ack"] = {**ack, **{k: _sendable(ack[k], n) for k, n in ACK_TEXT_LIMITS.items()}}
    return _encode(fields)
