"""`--agents N`: the same mission flown by a different number of agents.

A grid start is re-gridded: same spacing and centre, ids along x first, then y, then z, on
a near-square grid (the mission's grid is flat, or a line stays a line) or a near-cubic
one (the mission's grid has several layers); the grid's full box is centred where the
mission's was, the last row/layer may be partly filled. A `positions` start keeps its
first N rows (N larger than the list is an error). Steps for all agents stay steps for all
agents; explicit id lists and groups keep only the ids that still exist.
"""

from __future__ import annotations

import dataclasses
import math

from visswarm_fly.errors import InputError
from visswarm_fly.mission.physical import check_start
from visswarm_fly.mission.schema import AgentGroup, Mission, Vec3
from visswarm_fly.mission.schema import grid_positions as grid_places


def grid_positions(
    count: int, mission_shape: tuple[int, int, int], spacing: float, center: Vec3
) -> tuple[Vec3, ...]:
    """`count` grid places: near-square/near-cubic over the axes the mission's grid spans."""
    axes = [k for k in range(3) if mission_shape[k] > 1] or [0]
    side = max(1, math.ceil(count ** (1.0 / len(axes)) - 1e-9))
    shape = [1, 1, 1]
    for k in axes[:-1]:
        shape[k] = side
    shape[axes[-1]] = math.ceil(count / side ** (len(axes) - 1))
    return grid_places((shape[0], shape[1], shape[2]), spacing, center)[:count]


def _ids(agents: tuple[int, ...], old: int, new: int) -> tuple[int, ...]:
    if agents == tuple(range(1, old + 1)):
        return tuple(range(1, new + 1))
    return tuple(i for i in agents if i <= new)


def with_agent_count(mission: Mission, count: int, raw_start: object) -> Mission:
    """`mission` with `count` agents; `raw_start`: the file's `swarm.start` (YAML data)."""
    source = mission.source
    if count < 1:
        raise InputError(f"{source}: --agents: must be >= 1, got {count}")
    old = mission.swarm.agents
    grid = raw_start.get("grid") if isinstance(raw_start, dict) else None
    if grid is not None:
        shape = tuple(int(v) for v in grid["shape"])
        center = tuple(float(v) for v in grid.get("center", (0.0, 0.0, 10.0)))
        positions = grid_positions(count, shape, float(grid["spacing"]), center)  # type: ignore[arg-type]
    else:
        if count > old:
            raise InputError(
                f"{source}: swarm.start.positions: lists {old} positions, --agents asks for {count}"
            )
        positions = mission.swarm.start_positions[:count]
    swarm = dataclasses.replace(mission.swarm, agents=count, start_positions=positions)
    steps = tuple(
        dataclasses.replace(
            s, action=dataclasses.replace(s.action, agents=_ids(s.action.agents, old, count))
        )
        for s in mission.steps
    )
    groups: list[AgentGroup] = []
    for g in mission.groups:
        kept = _ids(g.agents, old, count)
        if kept:
            groups.append(dataclasses.replace(g, agents=kept))
    changed = dataclasses.replace(mission, swarm=swarm, steps=steps, groups=tuple(groups))
    check_start(changed)  # the new places must be flyable too (walls, geofence, overlap)
    for k, outsider in enumerate(mission.world.traffic if mission.world is not None else ()):
        if outsider.id <= count:  # an outsider's id must not be an agent's
            raise InputError(
                f"{source}: world.traffic[{k}].id: {outsider.id} is a swarm agent's id with "
                f"--agents {count}"
            )
    return changed




# --------------------------------------------------------------------------- cost

__all__ = ["grid_positions", "with_agent_count"]
