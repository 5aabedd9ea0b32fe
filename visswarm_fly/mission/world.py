"""The mission file's world: `world.obstacles`, `world.traffic` and `observation.classes`.

Read by the loader (`mission.loader`) into `core.obstacles.World` and the per-class
`core.params.ClassResponse`; every failure is one line, `FILE: FIELD: PROBLEM`, like every
other key. Positions local ENU (m), times mission time (s).

    world:
      obstacles:
        - cylinder: {center: [x, y], radius: r, bottom: z0, top: z1}   # bottom default 0
        - box: {min: [x, y, z], max: [x, y, z]}
        - sphere: {center: [x, y, z], radius: r}
      traffic:
        - {id: 101, radius: 1.0, path: [[t, x, y, z], ...]}           # linear between points
    observation:
      classes:
        obstacle: {s_rep, s_att, range, law, exponent, band, blind_spots, noise_std, lookahead}
        outsider: {...}                                                # null: not drawn
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TypeGuard

import numpy as np
import numpy.typing as npt

from visswarm_fly.core.obstacles import (
    Box,
    Cylinder,
    Obstacle,
    PathPoint,
    Sphere,
    Traffic,
    Vec3,
    World,
    obstacle_arrays,
    surface_distances,
)
from visswarm_fly.core.params import (
    BLIND_SPOTS,
    DEFAULT_CLASS_RESPONSES,
    ClassLaw,
    ClassResponse,
    ObservationConfig,
)
from visswarm_fly.errors import quoted
from visswarm_fly.json_value import JsonValue
from visswarm_fly.mission.fields import Section, kind

DEFAULT_RADIUS = 1.0  # m: an outsider's sphere when the mission names no radius for its id

MAX_OBSTACLES = 10_000  # world.obstacles
MAX_TRAFFIC = 1_000  # world.traffic
MAX_PATH_POINTS = 10_000  # world.traffic[k].path
CLASS_NAMES = tuple(DEFAULT_CLASS_RESPONSES)  # "obstacle", "outsider"
OBSTACLE_KINDS = ("cylinder", "box", "sphere")
LAWS = ("area", "width", "near")
MAX_BAND = 1.5707963267948966  # rad (π/2): the width law's rows within this of the horizon


def read_world(s: Section, agents: int) -> World:
    """The `world` section (`s`), for a swarm of ids 1..`agents`."""
    obstacles = tuple(
        _obstacle(s, i, raw) for i, raw in enumerate(_items(s, "obstacles", MAX_OBSTACLES))
    )
    traffic: list[Traffic] = []
    for i, raw in enumerate(_items(s, "traffic", MAX_TRAFFIC)):
        t = Section(s.source, s.field(f"traffic[{i}]"), raw)
        outsider = _traffic(t, agents)
        t.done()
        if any(other.id == outsider.id for other in traffic):
            raise t.error(f"id {outsider.id} is given to two outsiders", "id")
        traffic.append(outsider)
    s.done()
    return World(obstacles=obstacles, traffic=tuple(traffic))


def start_in_obstacle(
    world: World, starts: Sequence[Vec3] | npt.NDArray[np.float64], radius: float
) -> tuple[int, int, float] | None:
    """The first agent whose sphere (`radius`, m) at its start (m, W) touches an obstacle:
    (agent id, the obstacle's index in `world.obstacles`, the centre's distance to its
    surface m), or None. It would start in a contact."""
    if not world.obstacles or not len(starts):
        return None
    kinds = [type(o) for o in world.obstacles]
    # surface_distances orders its columns by kind: map them back to the file's order.
    order = [k for kind_ in (Cylinder, Box, Sphere) for k, t in enumerate(kinds) if t is kind_]
    d = surface_distances(np.asarray(starts, dtype=np.float64), obstacle_arrays(world.obstacles))
    touching = np.argwhere(d <= radius)
    if not len(touching):
        return None
    agent, column = (int(v) for v in touching[0])
    return agent + 1, order[column], float(d[agent, column])


def check_starts(s: Section, world: World, starts: Sequence[Vec3], radius: float) -> None:
    """`start_in_obstacle` as a one-line error on the obstacle's field."""
    found = start_in_obstacle(world, starts, radius)
    if found is not None:
        agent, index, distance = found
        raise s.error(
            f"agent {agent} starts within its radius ({radius:g} m) of this obstacle "
            f"(its centre {distance:.2f} m from the surface)",
            f"obstacles[{index}]",
        )


def _items(s: Section, key: str, limit: int) -> list[JsonValue]:
    value = s.raw(key, None)
    if value is None:
        return []
    if not isinstance(value, list):
        raise s.error(f"must be a list, got {kind(value)}", key)
    if len(value) > limit:
        raise s.error(f"must have at most {limit} entries, got {len(value)}", key)
    return value


def _obstacle(s: Section, index: int, raw: JsonValue) -> Obstacle:
    field = f"obstacles[{index}]"
    if not isinstance(raw, dict) or len(raw) != 1 or next(iter(raw)) not in OBSTACLE_KINDS:
        got = f"{{{', '.join(map(str, raw))}}}" if isinstance(raw, dict) else kind(raw)
        problem = f"must be one of {{cylinder: ...}}, {{box: ...}}, {{sphere: ...}}, got {got}"
        raise s.error(problem, field)
    name = next(iter(raw))
    o = Section(s.source, s.field(f"{field}.{name}"), raw[name])
    obstacle: Obstacle
    if name == "cylinder":
        center = o.vector("center", 2)
        radius = o.number("radius", positive=True)
        bottom = o.number("bottom", 0.0)
        top = o.number("top")
        if bottom >= top:
            raise o.error(f"must be above bottom ({bottom:g}), got {top:g}", "top")
        obstacle = Cylinder(center=center, radius=radius, bottom=bottom, top=top)
    elif name == "box":
        lo, hi = o.vector("min", 3), o.vector("max", 3)
        if any(a >= b for a, b in zip(lo, hi, strict=True)):
            raise o.error(f"every component of min {list(lo)} must be below max {list(hi)}", "min")
        obstacle = Box(min=lo, max=hi)
    else:
        obstacle = Sphere(center=o.vector("center", 3), radius=o.number("radius", positive=True))
    o.done()
    return obstacle


def _traffic(t: Section, agents: int) -> Traffic:
    outsider_id = t.integer("id", minimum=1)
    if outsider_id <= agents:
        raise t.error(f"must not be a swarm agent's id (1 to {agents}), got {outsider_id}", "id")
    radius = t.number("radius", positive=True)
    rows = t.raw("path")
    if not isinstance(rows, list) or not rows:
        raise t.error(f"must be a list of [t, x, y, z] points (one or more), got {kind(rows)}",
                      "path")
    if len(rows) > MAX_PATH_POINTS:
        raise t.error(f"must have at most {MAX_PATH_POINTS} points, got {len(rows)}", "path")
    path: list[PathPoint] = []
    for k, row in enumerate(rows):
        point = t.check_vector(row, f"path[{k}]", 4)
        if path and not point[0] > path[-1][0]:
            raise t.error(
                f"times must rise strictly: {point[0]:g} s after {path[-1][0]:g} s", f"path[{k}]"
            )
        path.append((point[0], point[1], point[2], point[3]))
    return Traffic(id=outsider_id, radius=radius, path=tuple(path))


def world_observation(base: ObservationConfig, world: World | None) -> ObservationConfig:
    """The swarm's observation before `observation` is read: with a world both classes are
    drawn with their defaults (`observation.classes` then changes them), without one neither."""
    if world is None:
        return base
    return dataclasses.replace(
        base,
        obstacle=DEFAULT_CLASS_RESPONSES["obstacle"],
        outsider=DEFAULT_CLASS_RESPONSES["outsider"],
    )


def read_classes(s: Section, base: ObservationConfig) -> dict[str, ClassResponse | None]:
    """`observation.classes` over `base`'s: {class name: its response, None = not drawn}."""
    changes: dict[str, ClassResponse | None] = {}
    for name in list(s.data):
        if name not in CLASS_NAMES:
            raise s.error(f"unknown class (classes: {', '.join(CLASS_NAMES)})", name)
        sub = s.section(name)
        if sub is None:  # `outsider: null`: that class is not drawn
            changes[name] = None
            continue
        start = getattr(base, name)
        changes[name] = _class(
            sub,
            start if start is not None else DEFAULT_CLASS_RESPONSES[name],
            name == "obstacle",
        )
        sub.done()
    s.done()
    return changes


def _is_law(value: object) -> TypeGuard[ClassLaw]:
    return value in LAWS


def _class(s: Section, base: ClassResponse, obstacle: bool) -> ClassResponse:
    if s.has("range") and s.data["range"] is None:
        s.raw("range")
        range_: float | None = None  # `range: null`: unlimited
    else:
        range_ = s.number("range", base.range, positive=True)
    law = s.raw("law", base.law)
    if not _is_law(law):
        raise s.error(f"unknown law (laws: {', '.join(LAWS)}), got {quoted(law)}", "law")
    if law == "near" and not obstacle:
        raise s.error("law 'near' reads obstacle hit distances: obstacles only", "law")
    return ClassResponse(
        s_rep=s.number("s_rep", base.s_rep, minimum=0.0),
        s_att=s.number("s_att", base.s_att, minimum=0.0),
        range=range_,
        law=law,
        exponent=s.number("exponent", base.exponent, positive=True),
        band=s.number("band", base.band, positive=True, maximum=MAX_BAND),
        blind_spots=s.choice("blind_spots", base.blind_spots, BLIND_SPOTS),
        noise_std=s.number("noise_std", base.noise_std, minimum=0.0),
        lookahead=s.number("lookahead", base.lookahead, minimum=0.0),
    )


__all__ = [
    "DEFAULT_RADIUS",
    "check_starts",
    "outsider_radius",
    "read_classes",
    "read_world",
    "start_in_obstacle",
    "world_observation",
]


def outsider_radius(outsider_id: int, radii: dict[int, float]) -> float:
    """An outsider's sphere (m): the mission's `world.traffic` radius of that id (`radii`),
    else DEFAULT_RADIUS (ADS-B carries no size)."""
    return radii.get(outsider_id, DEFAULT_RADIUS)
