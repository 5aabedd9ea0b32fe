"""The effects a decision asks for: what the agent (or a simulated or rehearsed agent) must
do, in order. Pure values; the interpreters carry them out (`agent.effects.EffectRunner` on
a vehicle, the simulator's agents on its model). Units: m above home, ENU m, m/s."""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Takeoff:
    altitude: float  # m above home


@dataclass(frozen=True)
class Hold:
    """Leave offboard (if in it) and let the autopilot hold position."""


@dataclass(frozen=True)
class Land:
    """Leave offboard (if in it) and land."""


@dataclass(frozen=True)
class Goto:
    position: Vec3  # local ENU about the mission origin, m


@dataclass(frozen=True)
class SwarmOn:
    """Fresh controller with no target (a follower), start offboard accelerations.

    `resume`: keep the target, direction or follower role the agent had (fresh PIDs).
    """

    resume: bool = False


@dataclass(frozen=True)
class SwarmOff:
    """Stop offboard accelerations (the agent then holds)."""


@dataclass(frozen=True)
class SetTarget:
    position: Vec3  # local ENU, m


@dataclass(frozen=True)
class TargetHere:
    """Target := where the agent is now (local ENU, m): it holds its place in the swarm."""


@dataclass(frozen=True)
class SetDirection:
    direction: Vec3  # unit vector, ENU


@dataclass(frozen=True)
class Release:
    """Drop the target: the agent becomes a follower."""


@dataclass(frozen=True)
class SetSpeed:
    on: bool
    target: float | None = None  # m/s


@dataclass(frozen=True)
class StopCommanding:
    """Stop sending setpoints; the autopilot's failsafe acts."""


Effect = (
    Takeoff
    | Hold
    | Land
    | Goto
    | SwarmOn
    | SwarmOff
    | SetTarget
    | TargetHere
    | SetDirection
    | Release
    | SetSpeed
    | StopCommanding
)


__all__ = [
    "Effect", "Goto", "Hold", "Land", "Release", "SetDirection", "SetSpeed", "SetTarget",
    "StopCommanding", "SwarmOff", "SwarmOn", "Takeoff", "TargetHere", "Vec3"
]
