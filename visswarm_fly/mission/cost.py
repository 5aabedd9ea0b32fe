"""What a simulation of a mission will cost before it runs: memory and time, estimated.

`check_cost` refuses a run beyond the limits (one line, exit 2, naming the key that bounds
it); `quadratic_warning` is the word `sim` and `check` print before a large run whose agents
each look at every other (no `observation.range`): legal, but its cost grows with the
square of the agents.
"""

from __future__ import annotations

import dataclasses

from visswarm_fly.errors import InputError
from visswarm_fly.mission.schema import Mission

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
    pairs: float  # ordered pairs of agents that look at each other with no range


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
    return Cost(
        memory_bytes=pairs * _PAIR_BYTES, seconds=seconds, all_pairs_agents=unranged, pairs=pairs
    )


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


QUADRATIC_PAIRS = 500 * 499  # ordered all-pairs lists past which `quadratic_warning` speaks


def quadratic_warning(mission: Mission) -> str:
    """One line when the agents without a range make more than QUADRATIC_PAIRS ordered
    pairs ("" otherwise): the estimate, and the key that bounds it."""
    cost = estimate_cost(mission)
    if cost.pairs <= QUADRATIC_PAIRS:
        return ""
    return (
        f"observation.range: {cost.all_pairs_agents} agents without a range each look at every "
        f"other: the cost grows with the square of the agents (~{cost.memory_bytes / 2**20:.0f}"
        f" MiB of neighbour lists, ~{cost.seconds:.0f} s estimated); observation.range bounds it"
    )


__all__ = ["Cost", "check_cost", "estimate_cost", "quadratic_warning"]
