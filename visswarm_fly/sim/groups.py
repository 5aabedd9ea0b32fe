"""The simulator's controller groups: the agents that share one controller + observation
config (and `sim.max_accel`), each group with its one `SwarmController` (a
`core.world.WorldController` when the mission has a `world`).

The groups are in the order of their first agent in the mission; a controller is made
with the simulation's one Generator (its draws happen in group order every tick).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from visswarm_fly.core.params import ControllerConfig, ObservationConfig
from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.core.world import WorldController, WorldWatch
from visswarm_fly.mission.schema import Mission

IntArray = npt.NDArray[np.int64]


@dataclass
class ControllerGroup:
    """The agents that share one controller + observation config, and their controller."""

    agents: IntArray  # 0-based indices into the simulator's arrays
    controller: SwarmController
    ranged: bool
    active: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))


def controller_groups(
    mission: Mission, rng: np.random.Generator, world: WorldWatch | None
) -> tuple[list[ControllerGroup], IntArray, IntArray]:
    """The mission's groups (each controller switched off), each agent's group and its
    row in its group (0-based indices into the simulator's arrays)."""
    m = mission
    configs: dict[tuple[ControllerConfig, ObservationConfig, float], list[int]] = {}
    for k, agent_id in enumerate(m.agent_ids):
        key = (
            m.controller_for(agent_id),
            m.observation_for(agent_id),
            m.sim_for(agent_id).max_accel,
        )
        configs.setdefault(key, []).append(k)
    groups: list[ControllerGroup] = []
    group_of = np.zeros(len(m.agent_ids), dtype=np.int64)
    local = np.zeros(len(m.agent_ids), dtype=np.int64)
    for g, ((controller, observation, max_accel), members) in enumerate(configs.items()):
        agents = np.array(members, dtype=np.int64)
        swarm = (
            SwarmController(controller, observation, len(agents), max_accel, rng)
            if world is None
            else WorldController(
                controller, observation, len(agents), max_accel, rng, world.obstacles
            )
        )
        swarm.set_active(None, False)
        groups.append(
            ControllerGroup(
                agents, swarm, observation.range is not None, np.zeros(len(agents), dtype=bool)
            )
        )
        group_of[agents] = g
        local[agents] = np.arange(len(agents))
    return groups, group_of, local


__all__ = ["ControllerGroup", "controller_groups"]
