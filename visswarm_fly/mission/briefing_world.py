"""The world part of `visswarm-fly check`'s briefing (`mission.briefing`): what is in the sky
besides the swarm, how each class is answered, and what in it is probably not meant.

Pure: a validated `Mission` in, lines and warnings out (no I/O, no clock). Positions local
ENU about the mission origin (m), times mission time (s). A mission without `world` gets
no line and no warning from here.

Warnings (what is legal but probably not meant):
- an agent that starts within `START_CLEARANCE` (m, centre to surface) of an obstacle (the
  loader refuses a start within the agent's radius; nearer than this the obstacle law
  pushes hard from the first tick);
- a target inside an obstacle, or within the swarm's extent of one (the largest distance of
  a start from the starts' centre, plus the agent's radius: the swarm gathers about the
  target in about the shape it started in, so some agents would settle against it);
- an outsider whose id is a swarm agent's (the loader refuses it; an agent ignores ADS-B
  reports of a swarm agent's id, so it would never be seen);
- an outsider that is never in the world before `sim.duration`;
- a note: part of an outsider's path outside the geofence (the agents do not follow it
  there; it is drawn and measured wherever it is).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from visswarm_fly.core.obstacles import (
    Box,
    Cylinder,
    Obstacle,
    Sphere,
    Traffic,
    World,
    obstacle_arrays,
    surface_distances,
)
from visswarm_fly.core.params import ClassResponse, ObservationConfig
from visswarm_fly.mission.schema import Mission, TargetAction

START_CLEARANCE = 2.0  # m: a start nearer an obstacle's surface than this is warned of

Vec3 = tuple[float, float, float]


def _g(v: float) -> str:
    return f"{v:g}"


def _point(p: Sequence[float]) -> str:
    return "[" + ", ".join(f"{c:g}" for c in p) + "]"


def _span(lo: float, hi: float) -> str:
    return _g(lo) if lo == hi else f"{lo:g}..{hi:g}"


def _bounds(obstacle: Obstacle) -> tuple[Vec3, Vec3]:
    """The obstacle's axis-aligned bounding box (min, max), m."""
    if isinstance(obstacle, Cylinder):
        (x, y), r = obstacle.center, obstacle.radius
        return (x - r, y - r, obstacle.bottom), (x + r, y + r, obstacle.top)
    if isinstance(obstacle, Box):
        return obstacle.min, obstacle.max
    (x, y, z), r = obstacle.center, obstacle.radius
    return (x - r, y - r, z - r), (x + r, y + r, z + r)


def _kind_line(name: str, found: list[Obstacle]) -> str:
    """One kind of obstacle: how many, their sizes and the box they fill."""
    lo = np.min([_bounds(o)[0] for o in found], axis=0)
    hi = np.max([_bounds(o)[1] for o in found], axis=0)
    extent = (f"within x {_span(round(lo[0], 3), round(hi[0], 3))}, "
              f"y {_span(round(lo[1], 3), round(hi[1], 3))}, "
              f"z {_span(round(lo[2], 3), round(hi[2], 3))} m")
    plural = "" if len(found) == 1 else ("es" if name == "box" else "s")
    if name == "cylinder":
        cylinders = [o for o in found if isinstance(o, Cylinder)]
        radii = [o.radius for o in cylinders]
        tall = [o.top - o.bottom for o in cylinders]
        size = f"radius {_span(min(radii), max(radii))} m, {_span(min(tall), max(tall))} m tall"
    elif name == "box":
        boxes = [o for o in found if isinstance(o, Box)]
        sizes = sorted({"x".join(f"{b - a:g}" for a, b in zip(o.min, o.max, strict=True))
                        for o in boxes})
        size = ("size " if len(sizes) == 1 else "sizes ") + ", ".join(sizes[:4])
        size += (", ..." if len(sizes) > 4 else "") + " m"
    else:
        radii = [o.radius for o in found if isinstance(o, Sphere)]
        size = f"radius {_span(min(radii), max(radii))} m"
    return f"    {len(found)} {name}{plural} ({size}), {extent}"


def _outsider_line(outsider: Traffic) -> str:
    path = outsider.path
    start, end = path[0], path[-1]
    if len(path) == 1:
        where = f"still at {_point(start[1:])} from {start[0]:g} s on"
    else:
        length = sum(
            math.dist(a[1:], b[1:]) for a, b in itertools.pairwise(path)
        )
        duration = end[0] - start[0]
        where = (f"present {start[0]:g}..{end[0]:g} s, from {_point(start[1:])} to "
                 f"{_point(end[1:])} ({length:.0f} m in {len(path) - 1} leg(s), "
                 f"{length / duration:.2g} m/s on average)")
    return f"    id {outsider.id}: radius {outsider.radius:g} m, {where}"


def response_text(name: str, cfg: ClassResponse | None) -> str:
    """A class's response in force: its law and the keys that law reads."""
    if cfg is None:
        return f"{name}: not drawn (null): the agents are blind to it"
    reach = "unlimited" if cfg.range is None else f"{cfg.range:g} m"
    along = "along each pixel's ray" if name == "obstacle" else "centre distance"
    parts = [f"law {cfg.law}", f"s_rep {cfg.s_rep:g}"]
    if cfg.law == "area":
        parts.append(f"s_att {cfg.s_att:g}")
    parts.append(f"range {reach} ({along})")
    if cfg.law in ("width", "near"):
        parts += [f"exponent {cfg.exponent:g}",
                  f"band {cfg.band:.4g} rad ({math.degrees(cfg.band):.3g} deg)"]
    if cfg.law == "near":
        parts.append(f"lookahead {cfg.lookahead:g} s")
    if name == "outsider":
        parts += [f"blind_spots {cfg.blind_spots}", f"noise_std {cfg.noise_std:g} m"]
    return f"{name}: " + ", ".join(parts)


def _classes(observation: ObservationConfig) -> tuple[str, str]:
    return (response_text("obstacle", observation.obstacle),
            response_text("outsider", observation.outsider))


def world_lines(mission: Mission) -> list[str]:
    """The briefing's `world:` lines (none without a world)."""
    world = mission.world
    if world is None:
        return []
    lines = ["world:"]
    if world.obstacles:
        lines.append(f"  obstacles: {len(world.obstacles)}")
        for name, kind in (("cylinder", Cylinder), ("box", Box), ("sphere", Sphere)):
            found = [o for o in world.obstacles if isinstance(o, kind)]
            if found:
                lines.append(_kind_line(name, found))
    else:
        lines.append("  obstacles: none")
    if world.traffic:
        lines.append(f"  outsiders (world.traffic; in flight: ADS-B): {len(world.traffic)}")
        lines.extend(_outsider_line(t) for t in world.traffic)
    else:
        lines.append("  outsiders: none")
    c = mission.controller
    lines.append("  responses (observation.classes; peers: controller.*):")
    lines.append(f"    peers: s_rep {c.s_rep:g}, s_att {c.s_att:g}, response {c.response}")
    swarm = _classes(mission.observation)
    lines.extend(f"    {text}" for text in swarm)
    for k, group in enumerate(mission.groups):
        own = _classes(group.observation)
        for text, base in zip(own, swarm, strict=True):
            if text != base:
                lines.append(f"    groups[{k}] ({_ids(group.agents)}): {text}")
    return lines


def _ids(ids: Sequence[int]) -> str:
    return ("agent " if len(ids) == 1 else "agents ") + ", ".join(map(str, sorted(ids)))


def swarm_extent(mission: Mission) -> float:
    """How far the swarm reaches about its centre (m): the largest distance of a start from
    the starts' centre, plus the agent's radius."""
    starts = np.asarray(mission.swarm.start_positions, dtype=np.float64).reshape(-1, 3)
    spread = float(np.linalg.norm(starts - starts.mean(axis=0), axis=1).max())
    return spread + mission.swarm.radius


def _nearest(world: World, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per point: the least distance (m) to an obstacle's surface, and that obstacle's index
    in `world.obstacles`."""
    kinds = [type(o) for o in world.obstacles]
    order = np.array(
        [k for kind in (Cylinder, Box, Sphere) for k, t in enumerate(kinds) if t is kind]
    )
    d = surface_distances(points, obstacle_arrays(world.obstacles))
    column = np.argmin(d, axis=1)
    return d[np.arange(len(points)), column], order[column]


def target_problem(mission: Mission, point: Vec3, extent: float) -> str:
    """Why a target position is probably not meant in this world ("" = it is fine)."""
    world = mission.world
    if world is None or not world.obstacles:
        return ""
    distance, index = (float(v[0]) for v in _nearest(world, np.array([point], dtype=float)))
    where = f"world.obstacles[{int(index)}]"
    if distance <= mission.swarm.radius:
        inside = "inside" if distance <= 0.0 else "within the agents' radius of"
        return (f"{_point(point)} is {inside} {where} ({distance:.2f} m from its surface): "
                "no agent can reach it without touching it")
    if distance < extent:
        return (f"{_point(point)} is {distance:.2f} m from {where}'s surface, within the "
                f"swarm's extent ({extent:.1f} m): the swarm gathers about it, some agents "
                "against the obstacle")
    return ""


def world_warnings(mission: Mission) -> list[str]:
    """The world's warnings of the starts, the targets and the outsiders (see the module)."""
    world = mission.world
    if world is None:
        return []
    warnings: list[str] = []
    if world.obstacles:
        starts = np.asarray(mission.swarm.start_positions, dtype=np.float64).reshape(-1, 3)
        distance, index = _nearest(world, starts)
        near = np.flatnonzero(distance < START_CLEARANCE)
        if len(near):
            k = int(near[np.argmin(distance[near])])
            who = _ids([int(i) + 1 for i in near])
            warnings.append(
                f"world: {who} {'starts' if len(near) == 1 else 'start'} within "
                f"{START_CLEARANCE:g} m of an obstacle's surface "
                f"(agent {k + 1}: {distance[k]:.2f} m from world.obstacles[{int(index[k])}]): "
                "the obstacle law pushes hard from the first tick"
            )
        extent = swarm_extent(mission)
        for step in mission.steps:
            a = step.action
            if isinstance(a, TargetAction) and a.position is not None:
                problem = target_problem(mission, a.position, extent)
                if problem:
                    name = f" ({step.name})" if step.name else ""
                    warnings.append(f"step {step.index}{name}: target {problem}")
    agents = set(mission.agent_ids)
    fence = mission.flight.geofence
    for k, outsider in enumerate(world.traffic):
        field = f"world.traffic[{k}] (id {outsider.id})"
        if outsider.id in agents:
            warnings.append(f"{field}: the id of a swarm agent: the agents ignore ADS-B "
                            "reports of a swarm agent's id, so it is never seen")
        if outsider.path[0][0] > mission.sim.duration:
            warnings.append(f"{field}: first present at {outsider.path[0][0]:g} s, after "
                            f"sim.duration ({mission.sim.duration:g} s): never seen in the "
                            "simulator")
        if fence is not None:
            # the fence is convex: a leg lies inside it exactly when both its ends do
            outside = [p for p in outsider.path if not fence.contains((p[1], p[2], p[3]))]
            if outside:
                warnings.append(
                    f"note: {field}: part of its path is outside the geofence (from "
                    f"{_point(outside[0][1:])} at {outside[0][0]:g} s): the agents do not "
                    "follow it there; it is drawn and measured wherever it is"
                )
    return warnings


__all__ = [
    "START_CLEARANCE",
    "response_text",
    "swarm_extent",
    "target_problem",
    "world_lines",
    "world_warnings",
]
