"""The effects a decision asks for: what the agent (or a simulated or rehearsed agent) must
do, in order, and the one interface that carries them out.

Effects are pure values. An interpreter implements `EffectHandler` (one method per effect;
the vehicle's effects alone: `VehicleEffectHandler`) and `dispatch` calls the method that
an effect's kind names: the one place where the kinds are told apart. The onboard agent's
immediate and autopilot parts (`agent.effects`, also in every rehearsal) and the
simulator's motion and controller parts (`sim.agents`, `sim.runner`) are such handlers.
Units: m above home, ENU m, m/s."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, TypeVar

Vec3 = tuple[float, float, float]


def coordinates(v: Vec3) -> Vec3:
    """`v`'s three coordinates as Python floats, as effects carry them (units and frame
    unchanged: m local ENU, or a unit vector)."""
    return (float(v[0]), float(v[1]), float(v[2]))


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



# The effects the autopilot carries out (the rest act on the swarm controller alone).
VehicleEffect = Takeoff | Hold | Land | Goto | SwarmOn | StopCommanding

R = TypeVar("R", covariant=True)


class VehicleEffectHandler(Protocol[R]):
    """What an interpreter does for each effect that concerns the vehicle."""

    def takeoff(self, effect: Takeoff) -> R: ...
    def hold(self, effect: Hold) -> R: ...
    def land(self, effect: Land) -> R: ...
    def goto(self, effect: Goto) -> R: ...
    def swarm_on(self, effect: SwarmOn) -> R: ...
    def stop_commanding(self, effect: StopCommanding) -> R: ...


class EffectHandler(VehicleEffectHandler[R], Protocol[R]):
    """What an interpreter does for each effect."""

    def swarm_off(self, effect: SwarmOff) -> R: ...
    def set_target(self, effect: SetTarget) -> R: ...
    def target_here(self, effect: TargetHere) -> R: ...
    def set_direction(self, effect: SetDirection) -> R: ...
    def release(self, effect: Release) -> R: ...
    def set_speed(self, effect: SetSpeed) -> R: ...


def dispatch_vehicle(effect: VehicleEffect, handler: VehicleEffectHandler[R]) -> R:
    """`handler`'s method for `effect`, called with it."""
    match effect:
        case Takeoff():
            return handler.takeoff(effect)
        case Hold():
            return handler.hold(effect)
        case Land():
            return handler.land(effect)
        case Goto():
            return handler.goto(effect)
        case SwarmOn():
            return handler.swarm_on(effect)
        case StopCommanding():
            return handler.stop_commanding(effect)
    raise TypeError(f"not a vehicle effect: {effect!r}")


def dispatch(effect: Effect, handler: EffectHandler[R]) -> R:
    """`handler`'s method for `effect`, called with it."""
    match effect:
        case SwarmOff():
            return handler.swarm_off(effect)
        case SetTarget():
            return handler.set_target(effect)
        case TargetHere():
            return handler.target_here(effect)
        case SetDirection():
            return handler.set_direction(effect)
        case Release():
            return handler.release(effect)
        case SetSpeed():
            return handler.set_speed(effect)
    return dispatch_vehicle(effect, handler)


__all__ = [
    "Effect", "EffectHandler", "Goto", "Hold", "Land", "Release", "SetDirection", "SetSpeed",
    "SetTarget", "StopCommanding", "SwarmOff", "SwarmOn", "Takeoff", "TargetHere", "Vec3",
    "VehicleEffect", "VehicleEffectHandler", "coordinates", "dispatch", "dispatch_vehicle"
]
