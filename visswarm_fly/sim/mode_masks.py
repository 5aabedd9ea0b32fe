"""What the simulator derives from the agents' motion modes (`agents`: GROUND, CLIMB, HOVER,
GOTO, SWARM, DESCEND), and the neighbour index over the agents drawn.

The modes change only when a step fires or a climb or landing ends: then `stale` is set
and the masks are recomputed once, at the next look (`refresh`). The neighbour index
(`sim.neighbours`) holds the drawn agents' positions of this tick once `index_swarm` has
run (`indexed`); with a range it is rebuilt every tick, for all pairs only with the masks.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from visswarm_fly.sim.agents import CLIMB, DESCEND, GOTO, GROUND, HOVER, SWARM
from visswarm_fly.sim.groups import ControllerGroup
from visswarm_fly.sim.neighbours import NeighbourIndex

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


class ModeMasks:
    """The masks over the agents (N,) derived from their motion modes `mode` (changed only
    by `agents.SimAgents`), and `index`, the neighbour index over those drawn."""

    def __init__(
        self, mode: npt.NDArray[np.int8], groups: list[ControllerGroup], index: NeighbourIndex
    ) -> None:
        n = len(mode)
        self.mode = mode
        self.groups = groups
        self.index = index
        self.stale = True  # the modes changed since the masks were computed
        self.indexed = False  # the neighbour index holds this tick's positions and swarm
        self.in_swarm = np.zeros(n, dtype=bool)  # drawn: HOVER, GOTO or SWARM
        self.members = np.zeros(0, dtype=np.int64)  # the drawn agents' indices
        self.all_in_swarm = False
        self.moving = np.zeros(n, dtype=bool)  # not GROUND: the physics moves it
        self.braking = np.zeros(n, dtype=bool)  # moving, not flown by its controller
        self.any_braking = False
        self.any_profile = False  # some agent climbs or lands
        # per group: its agents flown by the controller (SWARM)
        self.wanted: list[BoolArray] = [g.active for g in groups]
        self.everyone_flown = False  # every agent in the swarm and flown by its controller

    def refresh(self) -> None:
        """Recompute what depends only on the motion modes."""
        mode = self.mode
        controlled = mode == SWARM
        np.logical_or(controlled, (mode == HOVER) | (mode == GOTO), out=self.in_swarm)  # drawn
        self.members = np.flatnonzero(self.in_swarm).astype(np.int64)
        self.all_in_swarm = len(self.members) == len(mode)
        np.not_equal(mode, GROUND, out=self.moving)
        self.any_profile = bool(np.any((mode == CLIMB) | (mode == DESCEND)))
        np.logical_and(self.moving, ~controlled, out=self.braking)  # a profile or the brake
        self.any_braking = bool(self.braking.any())
        self.everyone_flown = bool(controlled.all())
        for g, group in enumerate(self.groups):
            self.wanted[g] = controlled[group.agents]
        self.stale = False
        self.indexed = False

    def index_swarm(self, positions: FloatArray) -> None:
        """The neighbour index over the drawn agents at `positions` (N, 3) m ENU."""
        if self.stale:
            self.refresh()
        if not self.indexed:
            self.index.update(positions, self.in_swarm)
            self.indexed = True


__all__ = ["ModeMasks"]
