"""The world in each agent's picture: what it sees of obstacles and outsiders, how near it came.

Only a mission with a `world` gets here (the simulator, and the agent's step with N = 1);
without one the simulator runs its batched path untouched (`core.swarm_controller`).

- `WorldController`: a `SwarmController` whose vision step draws, for each agent, the
  semantic image (`core.semantic.render_semantic`): its peers as today (noise, range and
  blind spots of `observation`), the outsiders present at this tick as spheres of their
  radii (through the outsider class's range, blind spots and noise, like peers) and the
  obstacles (in W, from the agent's position and heading, within the obstacle class's
  range), and answers it with `core.semantic.semantic_acceleration` (peers with the
  controller's s_rep/s_att, each class with its own law). The rest of the step (the
  augmented controller, the clamp) is the SwarmController's own.
- `WorldWatch`: per tick, the least distance (m) from any airborne agent's centre to any
  obstacle's surface (negative inside) and to any present outsider's surface, and the
  running count of contacts: an agent's sphere (swarm radius) starting to touch an
  obstacle or an outsider's sphere (onsets, per agent and object, not ticks).

Determinism: the observation noise comes from the run's one Generator, in agent order,
peers first, then outsiders.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from visswarm_fly.core.augmented import float_rows, float_vector
from visswarm_fly.core.observation import neighbours_in_view
from visswarm_fly.core.obstacles import (
    ObstacleArrays,
    TrafficState,
    World,
    contact_onsets,
    empty_obstacles,
    obstacle_arrays,
    outsider_distances,
    surface_distances,
    traffic_at,
)
from visswarm_fly.core.params import ClassResponse, ControllerConfig, ObservationConfig
from visswarm_fly.core.swarm_controller import SwarmController, zero_unusable_rows

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def no_traffic() -> TrafficState:
    """No outsider in the world."""
    return traffic_at((), 0.0)


class WorldController(SwarmController):
    """`SwarmController` with obstacles and outsiders in every agent's picture.

    `obstacles` (W) are fixed; `outsiders` (set by the simulator before each step) are the
    ones present at this tick. Inactive agents draw nothing (their output is zero anyway).
    """

    def __init__(
        self,
        controller: ControllerConfig,
        observation: ObservationConfig,
        n: int,
        max_accel: float,
        rng: np.random.Generator,
        obstacles: ObstacleArrays,
    ) -> None:
        super().__init__(controller, observation, n, max_accel, rng)
        self.obstacles = obstacles if observation.obstacle is not None else empty_obstacles()
        self.outsiders = no_traffic()
        self._depth = np.empty(observation.resolution)  # obstacle pixels' hit distances (m)

    def step(
        self,
        positions: ArrayLike,
        velocities: ArrayLike,
        headings: ArrayLike,
        neighbour_positions: ArrayLike,
        starts: ArrayLike,
        dt: float,
    ) -> FloatArray:
        """As `SwarmController.step`, with the world drawn into each agent's picture."""
        n = self.n
        p = float_rows(positions, n, 3)
        v = float_rows(velocities, n, 3)
        psi = float_vector(headings, n)
        others = float_rows(neighbour_positions, -1, 3)
        csr = np.ascontiguousarray(starts, dtype=np.int64).reshape(-1)
        if csr.shape[0] != n + 1 or csr[0] != 0 or csr[-1] != others.shape[0]:
            raise ValueError("starts must be N + 1 row offsets rising from 0 to len(neighbours)")
        visual_world = np.zeros((n, 3))
        seen_counts = np.zeros(n, dtype=np.int64)
        for i in np.flatnonzero(self.active).tolist():
            a_local, seen_counts[i] = self._see(others[csr[i] : csr[i + 1]], p[i], v[i], psi[i])
            c, s = math.cos(psi[i]), math.sin(psi[i])
            visual_world[i] = (c * a_local[0] - s * a_local[1], s * a_local[0] + c * a_local[1],
                               a_local[2])
        self.seen_counts = seen_counts
        self.visual_world = visual_world
        accel = self.augmented.step_rows(visual_world, p, v, dt, self.rng)
        non_finite = self._non_finite
        if zero_unusable_rows(accel, self.active, non_finite):
            self.augmented.reset(non_finite)
            self.non_finite_steps += non_finite
        return accel

    def _see(self, peers_world: FloatArray, p: FloatArray, v: FloatArray, psi: float
             ) -> tuple[FloatArray, int]:
        """a_vis in L (m/s²) of one agent at p (W) with velocity v (W, m/s) and heading psi,
        and how many peers it saw."""
        from visswarm_fly.core import semantic  # only a world needs it

        o = self.observation
        peers = neighbours_in_view(_to_local(peers_world, p, psi), o, self.rng)
        centres, radii = np.zeros((0, 3)), np.zeros(0)
        outsider = o.outsider
        if outsider is not None and len(self.outsiders.radii):
            offsets = _to_local(self.outsiders.centres, p, psi)
            centres, radii = semantic.outsiders_in_view(
                offsets, self.outsiders.radii, outsider, self.rng
            )
        obstacle: ClassResponse | None = o.obstacle
        image = semantic.render_semantic(
            peers, o.radius, centres, radii, self.obstacles, p, psi,
            None if obstacle is None else obstacle.range, o.resolution, self._depth,
        )
        c = self.controller
        cos, sin = math.cos(psi), math.sin(psi)
        a = semantic.semantic_acceleration(
            image, c.s_rep, c.s_att, c.response, obstacle, o.outsider, self._depth,
            (cos * v[0] + sin * v[1], cos * v[1] - sin * v[0]),  # v in L (m/s)
        )
        return np.asarray(a, dtype=np.float64), int(peers.shape[0])


def _to_local(points: FloatArray, p: FloatArray, psi: float) -> FloatArray:
    """t_W→L: points (K, 3) in W into the L of an agent at p with heading psi (m)."""
    c, s = math.cos(-psi), math.sin(-psi)
    d = points - p
    out = np.empty_like(d)
    out[:, 0] = c * d[:, 0] - s * d[:, 1]
    out[:, 1] = s * d[:, 0] + c * d[:, 1]
    out[:, 2] = d[:, 2]
    return out


class WorldWatch:
    """The world's metrics over a run: closest approaches and contacts (see the module)."""

    def __init__(self, world: World, agents: int, radius: float) -> None:
        self.world = world
        self.obstacles = obstacle_arrays(world.obstacles)
        self.radius = radius  # m, every agent's sphere
        self._touching_obstacles = np.zeros((agents, self.obstacles.total), dtype=bool)
        self._touching_outsiders = np.zeros((agents, len(world.traffic)), dtype=bool)
        self.contacts = 0
        self.closest_obstacle = math.inf
        self.closest_outsider = math.inf
        self.traffic = no_traffic()

    def outsiders_at(self, t: float) -> TrafficState:
        """The outsiders present at mission time t (s); remembered for `measure`."""
        self.traffic = traffic_at(self.world.traffic, t)
        return self.traffic

    def measure(self, positions: FloatArray, rows: npt.NDArray[np.int64]) -> tuple[float, float]:
        """This tick's closest distances (m; nan when nothing to measure) of the agents
        `rows` (indices into the agent arrays, positions of all agents (N, 3), W); counts
        the contacts that start now."""
        p = positions[rows]
        touching = np.zeros_like(self._touching_obstacles)
        closest_obstacle = math.nan
        if self.obstacles.total and len(rows):
            d = surface_distances(p, self.obstacles)
            closest_obstacle = float(d.min())
            touching[rows] = d <= self.radius
        self.contacts += contact_onsets(touching, self._touching_obstacles)
        self._touching_obstacles = touching
        touching = np.zeros_like(self._touching_outsiders)
        closest_outsider = math.nan
        traffic = self.traffic
        if len(traffic.radii) and len(rows):
            d = outsider_distances(p, traffic.centres, traffic.radii)
            closest_outsider = float(d.min())
            touching[np.ix_(rows, traffic.places)] = d <= self.radius
        self.contacts += contact_onsets(touching, self._touching_outsiders)
        self._touching_outsiders = touching
        # nan compares False: a tick with nothing to measure leaves the minima
        self.closest_obstacle = min(self.closest_obstacle, closest_obstacle, key=_nan_last)
        self.closest_outsider = min(self.closest_outsider, closest_outsider, key=_nan_last)
        return closest_obstacle, closest_outsider

    def summary(self) -> dict[str, object]:
        """summary.json's world keys: the least distances over the run (m; null: never
        measured) and the number of contacts."""
        return {
            "closest_obstacle": _rounded(self.closest_obstacle),
            "closest_outsider": _rounded(self.closest_outsider),
            "contacts": self.contacts,
        }


def _nan_last(x: float) -> float:
    return math.inf if math.isnan(x) else x


def _rounded(x: float) -> float | None:
    return round(x, 4) if math.isfinite(x) else None
