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
from typing import Any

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


def with_agent_count(mission: Mission, count: int, raw_start: Any) -> Mission:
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
    return changed




# --------------------------------------------------------------------------- cost

MAX_MEMORY_BYTES = 4 * 2**30  # what one simulation may plan to hold
MAX_ESTIMATED_S = 6 * 3600.0  # what one simulation may plan to take (wall-clock estimate)
_PAIR_BYTES = 32  # per ordered pair without a range: an int64 list entry + a relative xyz
_PAIR_S = 20e-9  # per ordered pair and control tick (observation + controller), rough
_AGENT_SUBSTEP_S = 10e-9  # per agent and physics substep (compiled point masses), rough
_TICK_S = 100e-6  # per control tick (Python overhead, CSV rows; ~165 us for 5 agents)


@dataclasses.dataclass(frozen=True)
class Cost:
    """What a simulation of a mission is estimated to need before it starts."""

    memory_bytes: float  # the all-pairs neighbour lists of the groups without a range
    seconds: float  # wall-clock, from per-pair, per-agent-step and per-tick rates
    all_pairs_agents: int  # agents in groups without observation.range


def estimate_cost(mission: Mission) -> Cost:
    """Rough upper estimate of memory and time (the rates are of a busy laptop core)."""
    groups: list[tuple[int, bool]] = []  # (agents, ranged) per group, the rest as one
    grouped = 0
    for g in mission.groups:
        groups.append((len(g.agents), g.observation.range is not None))
        grouped += len(g.agents)
    groups.append((mission.swarm.agents - grouped, mission.observation.range is not None))
    pairs = float(sum(n * (n - 1) for n, ranged in groups if not ranged))
    n = mission.swarm.agents
    sim = mission.sim
    ticks = sim.duration * sim.control_hz
    substeps = sim.duration * sim.physics_hz
    seconds = ticks * (pairs * _PAIR_S + _TICK_S) + substeps * n * _AGENT_SUBSTEP_S
    unranged = sum(n for n, ranged in groups if not ranged)
    return Cost(memory_bytes=pairs * _PAIR_BYTES, seconds=seconds, all_pairs_agents=unranged)


def check_cost(mission: Mission) -> Cost:
    """InputError when the estimate is beyond MAX_MEMORY_BYTES or MAX_ESTIMATED_S."""
    cost = estimate_cost(mission)
    source = mission.source
    n = mission.swarm.agents
    if cost.memory_bytes > MAX_MEMORY_BYTES:
        raise InputError(
            f"{source}: observation.range: {cost.all_pairs_agents} agents without a range need "
            f"~{cost.memory_bytes / 2**30:.3g} GiB of all-pairs neighbour lists (limit "
            f"{MAX_MEMORY_BYTES / 2**30:g} GiB): set observation.range or fly fewer agents"
        )
    if cost.seconds > MAX_ESTIMATED_S:
        raise InputError(
            f"{source}: sim: {n} agents for {mission.sim.duration:g} s at "
            f"{mission.sim.physics_hz} Hz would take ~{cost.seconds / 3600:.3g} h (limit "
            f"{MAX_ESTIMATED_S / 3600:g} h): lower sim.duration, sim.physics_hz or the agents"
            f"{', or set observation.range' if cost.all_pairs_agents > 1 else ''}"
        )
    return cost


__all__ = ["Cost", "check_cost", "estimate_cost", "grid_positions", "with_agent_count"]
