"""What the ground station asks of an agent: one frozen dataclass per command kind, with
exactly the fields that kind carries (`Order`, their union).

A `fadar.messages.Command` is the envelope (sequence number, stamp, sender, addressee,
execution time) around one order; the mission interpreter's requests, the ground
station's sends and the agent's decisions read the order's own type (`match`). `order_of`
builds one from a kind and its fields where text is turned into an order (the decoder, the
command line's one-shot commands).

Units and frames: positions and directions are local ENU about the mission origin
(m; a direction a unit vector); altitudes m (local z); speeds m/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal, TypeVar, get_args

Vec3 = tuple[float, float, float]
CommandKind = Literal[
    "takeoff", "goto", "swarm", "target", "direction", "release",
    "speed", "land", "hold", "abort", "heartbeat", "mission", "resume",
]
COMMAND_KINDS: tuple[str, ...] = get_args(CommandKind)


@dataclass(frozen=True)
class Takeoff:
    """Arm and climb to `altitude` (m, local z)."""

    kind: ClassVar[CommandKind] = "takeoff"
    altitude: float


@dataclass(frozen=True)
class Goto:
    """Fly to `position` (m, local ENU) and hold there, outside the swarm."""

    kind: ClassVar[CommandKind] = "goto"
    position: Vec3


@dataclass(frozen=True)
class Target:
    """The swarm's target for the agent: `position` (m, local ENU), or `here` (True: where
    the agent is when the order reaches it). Exactly one of the two."""

    kind: ClassVar[CommandKind] = "target"
    position: Vec3 | None = None
    here: bool = False

    def __post_init__(self) -> None:
        if (self.position is None) != self.here:
            raise ValueError("a target order needs exactly one of position and here")


@dataclass(frozen=True)
class Direction:
    """Fly the swarm towards `direction` (unit vector, ENU) instead of a target."""

    kind: ClassVar[CommandKind] = "direction"
    direction: Vec3


@dataclass(frozen=True)
class Swarm:
    """The swarm controller on (a follower until given a target) or off (hold)."""

    kind: ClassVar[CommandKind] = "swarm"
    on: bool


@dataclass(frozen=True)
class Speed:
    """The swarm's speed control on or off; `speed` its target (m/s; None: the default)."""

    kind: ClassVar[CommandKind] = "speed"
    on: bool
    speed: float | None = None


@dataclass(frozen=True)
class MissionHandOut:
    """The mission file's text `mission_yaml` and its `mission_hash`
    (`fadar.messages.mission_text_hash`: SHA-256 hex of the text)."""

    kind: ClassVar[CommandKind] = "mission"
    mission_yaml: str
    mission_hash: str


@dataclass(frozen=True)
class Release:
    """Drop the agent's target or direction: a follower again."""

    kind: ClassVar[CommandKind] = "release"


@dataclass(frozen=True)
class Land:
    """Land where the agent is."""

    kind: ClassVar[CommandKind] = "land"


@dataclass(frozen=True)
class Hold:
    """Hold position (the autopilot's hold)."""

    kind: ClassVar[CommandKind] = "hold"


@dataclass(frozen=True)
class Abort:
    """Hold, then land."""

    kind: ClassVar[CommandKind] = "abort"


@dataclass(frozen=True)
class Resume:
    """Back into the swarm from a failsafe or a hold, keeping the agent's target, direction
    or follower role."""

    kind: ClassVar[CommandKind] = "resume"


@dataclass(frozen=True)
class Heartbeat:
    """The ground station is there (the agents' ground-silence check)."""

    kind: ClassVar[CommandKind] = "heartbeat"


Order = (
    Takeoff | Goto | Target | Direction | Swarm | Speed | MissionHandOut
    | Release | Land | Hold | Abort | Resume | Heartbeat
)


_T = TypeVar("_T")


def _needed(value: _T | None, kind: str, name: str) -> _T:
    if value is None:
        raise ValueError(f"a {kind} order needs {name}")
    return value


# The orders without fields, by kind.
_FIELD_LESS: dict[str, Order] = {
    order.kind: order for order in (Release(), Land(), Hold(), Abort(), Resume(), Heartbeat())
}


def order_fields(order: Order) -> dict[str, object]:
    """The fields `order` carries, in its field order, the unset ones (None, a target's
    `here` when False) left out."""
    return {k: v for k, v in vars(order).items() if v is not None and not (k == "here" and not v)}


def order_of(
    kind: str,
    *,
    altitude: float | None = None,
    position: Vec3 | None = None,
    direction: Vec3 | None = None,
    on: bool | None = None,
    speed: float | None = None,
    mission_yaml: str | None = None,
    mission_hash: str | None = None,
    here: bool | None = None,
) -> Order:
    """The order of `kind` with these fields (None, and `here` False: not given); ValueError
    when the kind is unknown, a field it needs is missing or one it does not carry given."""
    if kind not in COMMAND_KINDS:
        raise ValueError(f"unknown command kind {kind!r}")
    given = {
        name for name, value in (
            ("altitude", altitude), ("position", position), ("direction", direction),
            ("on", on), ("speed", speed), ("mission_yaml", mission_yaml),
            ("mission_hash", mission_hash), ("here", here or None),
        ) if value is not None
    }

    def only(*names: str) -> None:
        extra = sorted(given - set(names))
        if extra:
            raise ValueError(f"a {kind} order carries no {', '.join(extra)}")

    match kind:
        case "takeoff":
            only("altitude")
            return Takeoff(_needed(altitude, kind, "altitude"))
        case "goto":
            only("position")
            return Goto(_needed(position, kind, "position"))
        case "target":
            only("position", "here")
            return Target(position, bool(here))
        case "direction":
            only("direction")
            return Direction(_needed(direction, kind, "direction"))
        case "swarm":
            only("on")
            return Swarm(_needed(on, kind, "on"))
        case "speed":
            only("on", "speed")
            return Speed(_needed(on, kind, "on"), speed)
        case "mission":
            only("mission_yaml", "mission_hash")
            return MissionHandOut(_needed(mission_yaml, kind, "mission_yaml"),
                                  _needed(mission_hash, kind, "mission_hash"))
    only()
    return _FIELD_LESS[kind]


__all__ = [
    "COMMAND_KINDS", "Abort", "CommandKind", "Direction", "Goto", "Heartbeat", "Hold", "Land",
    "MissionHandOut", "Order", "Release", "Resume", "Speed", "Swarm", "Takeoff", "Target",
    "Vec3", "order_fields", "order_of",
]
