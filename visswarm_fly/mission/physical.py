"""Can the mission's start be flown at all, and is a point one to send agents to?

The same file flies real drones: agents that overlap at the start (closer than two radii),
that start below the ground, outside the walls or outside the geofence are refused here,
once, for the loader and for every later change of the start (`sim --agents`). A point a
command or a step sends agents to (`point_problem`) is checked by the same rules, plus the
altitude band: by `check`, by the ground station before it sends, and again on board.

On board there is one more bound: the agent's own `HardLimits` (its command line:
`--max-radius`, `--max-altitude`), which no mission and no command widens. A target or
goto beyond them is refused (`point_refusal(..., limits)`), and so is a mission whose
start, geofence or steps reach beyond them (`mission_refusal`), or, in secure mode, a
handed-out mission without a geofence.
Local ENU about the mission origin, m; the ground is z = 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from visswarm_fly.mission.fields import MAX_MAGNITUDE, MissionError
from visswarm_fly.mission.hard_limits import DEFAULT_MAX_ALTITUDE, DEFAULT_MAX_RADIUS
from visswarm_fly.mission.schema import (
    Action,
    BoxFence,
    CylinderFence,
    Mission,
    TakeoffAction,
    TargetAction,
    Vec3,
)
from visswarm_fly.mission.world import start_in_obstacle

if TYPE_CHECKING:
    import numpy as np


def _where(p: Vec3) -> str:
    return "[" + ", ".join(f"{c:g}" for c in p) + "]"


def closest_pair(positions: np.ndarray, within: float) -> tuple[int, int, float] | None:
    """The closest pair (i < j, 0-based rows, distance) of `positions` (n, 3) among those
    closer than `within`, or None. A k-d tree: O(n log n) for 100 000 starts."""
    if len(positions) < 2:
        return None
    import numpy as np

    if len(positions) <= 1000:  # all pairs: cheaper than importing scipy (~0.2 s)
        i_all, j_all = np.triu_indices(len(positions), k=1)
        near = np.linalg.norm(positions[i_all] - positions[j_all], axis=1) <= within
        pairs = np.stack([i_all[near], j_all[near]], axis=1)
    else:
        from scipy.spatial import cKDTree

        pairs = cKDTree(positions).query_pairs(within, output_type="ndarray")
    if len(pairs) == 0:
        return None
    d = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
    k = int(np.argmin(d))
    i, j = sorted((int(pairs[k, 0]), int(pairs[k, 1])))
    return i, j, float(d[k])


def jittered_starts(mission: Mission, rng: np.random.Generator) -> np.ndarray:
    """The start positions as the simulator flies them (n, 3) m ENU: each plus a uniform
    offset in ±`swarm.start.jitter` per axis, drawn from `rng` (the simulator's own, seeded
    from `sim.seed`; its first draw)."""
    import numpy as np

    n = mission.swarm.agents
    starts = np.array(mission.swarm.start_positions, dtype=np.float64).reshape(n, 3)
    j = mission.swarm.jitter
    if j > 0.0:
        starts = starts + rng.uniform(-j, j, size=(n, 3))
    return starts


def check_start(mission: Mission, flown: np.ndarray | None = None) -> None:
    """Raise MissionError naming the first agent whose start cannot be flown: the
    mission's start positions, or `flown` (n, 3), the same after the simulator's jitter."""
    source = mission.source
    field = "swarm.start"
    starts: Sequence[Vec3] = mission.swarm.start_positions
    if flown is not None:
        field = (f"swarm.start.jitter ({mission.swarm.jitter:g} m, drawn with sim.seed "
                 f"{mission.sim.seed})")
        starts = [(float(x), float(y), float(z)) for x, y, z in flown]
    for k, p in enumerate(starts, start=1):
        if not all(abs(c) <= MAX_MAGNITUDE for c in p):
            raise MissionError(
                f"{source}: {field}: agent {k} starts at {_where(p)}, "
                f"more than {MAX_MAGNITUDE:g} m from the origin"
            )
        if p[2] < 0.0:
            raise MissionError(
                f"{source}: {field}: agent {k} starts below the ground at {_where(p)}"
            )
        walls = mission.controller_for(k).walls
        if walls is not None and not all(
            lo <= c <= hi for lo, c, hi in zip(walls.min, p, walls.max, strict=True)
        ):
            raise MissionError(
                f"{source}: {field}: agent {k} starts at {_where(p)}, outside the walls "
                f"{_where(walls.min)}..{_where(walls.max)} (controller.walls)"
            )
        fence = mission.flight.geofence
        if fence is not None and not fence.contains(p):
            raise MissionError(
                f"{source}: {field}: agent {k} starts at {_where(p)}, outside the geofence "
                "(flight.geofence)"
            )
    import numpy as np

    radius = mission.swarm.radius
    pair = closest_pair(np.asarray(starts, dtype=np.float64).reshape(-1, 3), 2.0 * radius)
    if pair is not None:
        i, j, d = pair
        raise MissionError(
            f"{source}: {field}: agents {i + 1} and {j + 1} start {d:.3g} m apart, closer than "
            f"two radii ({2 * radius:g} m, swarm.radius {radius:g}): they overlap"
        )


def point_problem(mission: Mission, point: Vec3, agents: tuple[int, ...]) -> str:
    """Why `point` (local ENU, m) is no place to send `agents` ("" = it is one): below the
    ground, outside the geofence (flight.geofence), or outside the walls or the altitude
    band of any of the agents (controller.walls / altitude_band, per group)."""
    if point[2] < 0.0:
        return f"{_where(point)} is below the ground (z < 0)"
    fence = mission.flight.geofence
    if fence is not None and not fence.contains(point):
        return f"{_where(point)} is outside the geofence (flight.geofence)"
    for agent_id in agents:
        controller = mission.controller_for(agent_id)
        walls = controller.walls
        if walls is not None and not all(
            lo <= c <= hi for lo, c, hi in zip(walls.min, point, walls.max, strict=True)
        ):
            return (
                f"{_where(point)} is outside the walls {_where(walls.min)}..{_where(walls.max)}"
                " (controller.walls)"
            )
        band = controller.altitude_band
        if band is not None and not band.min <= point[2] <= band.max:
            return (
                f"{_where(point)} is outside the altitude band {band.min:g}..{band.max:g} m"
                " (controller.altitude_band)"
            )
    return ""


def point_refusal(
    mission: Mission, kind: str, point: Vec3, agent_id: int, limits: HardLimits | None = None
) -> str:
    """The refusal of a `target` or `goto` to `point` for `agent_id` ("" = none): the same
    words from the ground station (which then does not send it), the onboard agent and
    the simulator's agents. The onboard agent gives its own `limits` too (checked first:
    no mission widens them)."""
    problem = limits.point_problem(point) if limits is not None else ""
    problem = problem or point_problem(mission, point, (agent_id,))
    return f"{kind} refused: {problem}" if problem else ""


NO_GEOFENCE = (
    "no geofence (flight.geofence): a secured agent takes no mission without one "
    "(--allow-no-geofence: its hard limits alone)"
)


@dataclass(frozen=True)
class HardLimits:
    """An agent's own bounds, from its command line, which no mission or command widens:
    `radius` m horizontally from the mission origin (`--max-radius`), `ceiling` m above
    it (`--max-altitude`); local ENU. Below the ground is the mission's (z < 0) concern."""

    radius: float = DEFAULT_MAX_RADIUS
    ceiling: float = DEFAULT_MAX_ALTITUDE

    def point_problem(self, point: Vec3) -> str:
        """Why `point` (local ENU, m) lies beyond these limits ("" = it does not); a
        non-finite point is beyond them."""
        aside = math.hypot(point[0], point[1])
        if not aside <= self.radius:
            return f"{_where(point)} is {aside:.0f} m from the mission origin, {self.beyond_radius}"
        if not point[2] <= self.ceiling:
            return f"{_where(point)} is {self.above_ceiling}"
        return ""

    def fence_problem(self, fence: BoxFence | CylinderFence) -> str:
        """Why the mission's geofence reaches beyond these limits ("" = it does not): its
        farthest point from the origin horizontally, or its top."""
        if isinstance(fence, CylinderFence):
            reach, top = math.hypot(*fence.center) + fence.radius, fence.ceiling
        else:
            east = max(abs(fence.min[0]), abs(fence.max[0]))
            north = max(abs(fence.min[1]), abs(fence.max[1]))
            reach, top = math.hypot(east, north), fence.max[2]
        if not reach <= self.radius:
            return f"reaches {reach:.0f} m from the mission origin, {self.beyond_radius}"
        if not top <= self.ceiling:
            return f"reaches {top:g} m up, {self.above_ceiling}"
        return ""

    @property
    def beyond_radius(self) -> str:
        """The words of a refusal beyond the radius."""
        return f"beyond this agent's hard radius {self.radius:g} m (--max-radius)"

    @property
    def above_ceiling(self) -> str:
        """The words of a refusal above the ceiling."""
        return f"above this agent's ceiling {self.ceiling:g} m (--max-altitude)"


DEFAULT_LIMITS = HardLimits()  # an agent's limits when its command line gives none


def mission_refusal(
    mission: Mission, agent_id: int, limits: HardLimits, need_geofence: bool
) -> str:
    """Why agent `agent_id` with `limits` must not take `mission` ("" = it may), the
    first found, as "<file>: <field>: <problem>": no geofence when `need_geofence` (a
    secured agent's hand-out); the geofence, the agent's start, the take-off altitude or
    a step's target or take-off (those that reach this agent) beyond `limits`."""
    source, fence = mission.source, mission.flight.geofence
    if fence is None and need_geofence:
        return f"{source}: {NO_GEOFENCE}"
    if fence is not None and (problem := limits.fence_problem(fence)):
        return f"{source}: flight.geofence: {problem}"
    starts = mission.swarm.start_positions
    if 1 <= agent_id <= len(starts):
        start = starts[agent_id - 1]
        if problem := limits.point_problem(start).removeprefix(f"{_where(start)} is "):
            where = _where(start)
            return f"{source}: swarm.start: agent {agent_id} starts at {where}, {problem}"
    altitude = mission.flight.takeoff_altitude
    if not altitude <= limits.ceiling:
        return f"{source}: flight.takeoff_altitude: {altitude:g} m is {limits.above_ceiling}"
    for step in mission.steps:
        problem = _step_problem(step.action, agent_id, limits)
        if problem:
            name = f"steps[{step.index}]" + (f" ({step.name})" if step.name else "")
            return f"{source}: {name}: {problem}"
    return ""


def _step_problem(action: Action, agent_id: int, limits: HardLimits) -> str:
    """Why a step's target or take-off for `agent_id` reaches beyond `limits` ("" = not)."""
    if agent_id not in action.agents:
        return ""
    if isinstance(action, TargetAction) and action.position is not None:
        problem = limits.point_problem(action.position)
        return f"target {problem}" if problem else ""
    if isinstance(action, TakeoffAction) and not action.altitude <= limits.ceiling:
        return f"takeoff to {action.altitude:g} m is {limits.above_ceiling}"
    return ""


__all__ = [
    "DEFAULT_LIMITS",
    "DEFAULT_MAX_ALTITUDE",
    "DEFAULT_MAX_RADIUS",
    "NO_GEOFENCE",
    "HardLimits",
    "check_start",
    "closest_pair",
    "jittered_starts",
    "mission_refusal",
    "point_problem",
    "point_refusal",
]


def check_world_start(mission: Mission, starts: np.ndarray) -> None:
    """MissionError when an agent's sphere touches an obstacle where it really starts
    (`starts` (N, 3), m, W: after the jitter, or a `--agents` regrid)."""
    assert mission.world is not None
    found = start_in_obstacle(mission.world, starts, mission.swarm.radius)
    if found is not None:
        agent, index, distance = found
        field = "swarm.start"
        if mission.swarm.jitter > 0.0:
            field = (f"swarm.start.jitter ({mission.swarm.jitter:g} m, drawn with sim.seed "
                     f"{mission.sim.seed})")
        raise MissionError(
            f"{mission.source}: {field}: agent {agent} starts within its radius "
            f"({mission.swarm.radius:g} m) of world.obstacles[{index}] (its centre "
            f"{distance:.2f} m from the surface)"
        )
