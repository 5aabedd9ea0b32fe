"""Typed snapshots of the swarm for the dashboard (what the page shows, nothing more).

Positions local ENU (m), ages in seconds, battery in % (None: not reported). With a
mission `world`: its obstacles (`ObstacleSnapshot`, fixed) and the outsiders the agents
report now (`OutsiderSnapshot`, from their statuses). The JSON
(`as_json`) has every text through `textsafe.printable`, keys too: the page sets it with
`textContent` only, and no control character reaches it either.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from visswarm_fly.core.obstacles import Box, Cylinder, Obstacle, Sphere
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.textsafe import printable

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class AgentSnapshot:
    id: int
    state: str  # the agent's lifecycle state, "?" without a fresh status
    flight_mode: str  # the autopilot's ("OFFBOARD", "HOLD", ...)
    offboard: bool
    armed: bool
    in_air: bool
    leader: bool  # has a target
    fix: int | None  # MAVLink GPS_FIX_TYPE of its last pose
    battery: float | None
    position: tuple[float, float, float] | None  # from its last pose, else its status
    link_age: float | None  # s since anything was heard from it
    pose_age: float | None  # s since its last pose
    dropped: dict[str, int]  # its drop counters by reason
    last_error: str
    key_in_use_twice: bool = False  # its key heard from two processes at once (revoke it)


@dataclass(frozen=True)
class StepSnapshot:
    index: int
    name: str
    action: str  # "target", "release", "land", ...
    status: str  # "fired", "running" (the last fired), "next", "waiting"


@dataclass(frozen=True)
class ObstacleSnapshot:
    """One of the mission's obstacles (m, local ENU): `kind` "cylinder" (vertical),
    "box" (axis-aligned) or "sphere"; `min`/`max` the corners of its bounding box (a box:
    the box itself); `radius` a cylinder's or a sphere's (None for a box)."""

    kind: str
    min: Vec3
    max: Vec3
    radius: float | None


@dataclass(frozen=True)
class OutsiderSnapshot:
    """An outsider (an aircraft not of the swarm) as the nearest agent reporting it draws
    it: `position` (m, local ENU), `distance` (m, from that agent's centre to the
    outsider's sphere of `radius` m; negative inside), `agent` that agent's id."""

    id: int
    position: Vec3
    radius: float
    distance: float
    agent: int


def obstacle_snapshots(obstacles: tuple[Obstacle, ...]) -> tuple[ObstacleSnapshot, ...]:
    """The mission's obstacles (`mission.world.obstacles`) as the page draws them."""
    out = []
    for o in obstacles:
        if isinstance(o, Cylinder):
            (x, y), r = o.center, o.radius
            low, high = (x - r, y - r, o.bottom), (x + r, y + r, o.top)
            out.append(ObstacleSnapshot("cylinder", low, high, r))
        elif isinstance(o, Box):
            out.append(ObstacleSnapshot("box", o.min, o.max, None))
        elif isinstance(o, Sphere):
            (x, y, z), r = o.center, o.radius
            out.append(ObstacleSnapshot("sphere", (x - r, y - r, z - r), (x + r, y + r, z + r), r))
    return tuple(out)


@dataclass(frozen=True)
class Snapshot:
    mission: str
    phase: str
    t: float  # mission time, s (0 before swarm on)
    paused: bool
    radius: float  # m, sphere radius
    agents: tuple[AgentSnapshot, ...]
    steps: tuple[StepSnapshot, ...]
    events: tuple[str, ...]  # the station's last event lines
    ground_dropped: dict[str, int]
    obstacles: tuple[ObstacleSnapshot, ...] = ()  # the mission's world (none without one)
    outsiders: tuple[OutsiderSnapshot, ...] = ()  # reported now, nearest first


def step_statuses(count: int, next_index: int) -> list[str]:
    """The status of each of `count` steps when `next_index` steps have fired."""
    out = []
    for k in range(count):
        if k < next_index - 1:
            out.append("fired")
        elif k == next_index - 1:
            out.append("running")
        elif k == next_index:
            out.append("next")
        else:
            out.append("waiting")
    return out


def _shown(value: object) -> JsonValue:
    """A snapshot's value as JSON: nan / inf as None (the page's JSON has no NaN), text
    (keys too) through `printable`, tuples as lists; TypeError for what JSON has not."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, str):
        return printable(value)
    if value is None or isinstance(value, bool | int | float):
        return value
    if isinstance(value, list | tuple):
        return [_shown(v) for v in value]
    if isinstance(value, dict):
        return {printable(str(k)): _shown(v) for k, v in value.items()}
    raise TypeError(f"a snapshot holds {type(value).__name__}, which JSON has not")


def as_json(snapshot: Snapshot) -> JsonObject:
    """The snapshot as the page reads it (`_shown`)."""
    return {printable(k): _shown(v) for k, v in asdict(snapshot).items()}


__all__ = [
    "AgentSnapshot", "ObstacleSnapshot", "OutsiderSnapshot", "Snapshot", "StepSnapshot",
    "as_json", "obstacle_snapshots", "step_statuses",
]
