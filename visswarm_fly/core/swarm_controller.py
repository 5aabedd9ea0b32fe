"""The whole controller of one or many agents: what the simulator and the onboard agent call.

For N controlled agents sharing one ControllerConfig and ObservationConfig, one step is

    neighbour world positions --t_W→L--> offsets in each agent's L
        --neighbours_in_view (noise, range, blind spots)--> what each agent can see
        --visual_accelerations_batch (render + react)--> a_vis in L
        --Rz(ψ)--> a_vis in W --AugmentedController--> a_aug in W, |a_aug| <= max_accel

Neighbour positions are used only to draw each agent's picture, then thrown away (spec
section 2). Neighbours come as CSR: agent i's neighbours are rows starts[i]:starts[i+1] of
`neighbour_positions` (world ENU, m). The onboard agent uses N = 1, the simulator N = all.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core.augmented import AugmentedController
from visswarm_fly.core.frames import local_to_world_vector, world_to_local
from visswarm_fly.core.observation import add_position_noise, visible_mask
from visswarm_fly.core.params import ControllerConfig, ObservationConfig
from visswarm_fly.core.pid import BoolArray, FloatArray, as_mask
from visswarm_fly.core.visual import visual_accelerations_batch

IntArray = NDArray[np.int64]


def visible_neighbours(
    offsets_local: FloatArray,
    starts: IntArray,
    config: ObservationConfig,
    rng: np.random.Generator | None,
) -> tuple[FloatArray, IntArray]:
    """`observation.neighbours_in_view` for every agent's CSR block at once.

    The same two steps on all T rows together: noise (`add_position_noise`), then the range
    and blind-spot filter (`visible_mask`) on the noisy offsets. Returns the kept offsets in
    L (M, 3) and their CSR `starts` (N+1,): agent i keeps rows starts[i]:starts[i+1].
    """
    noisy = add_position_noise(offsets_local, config.noise_std, rng)
    keep = visible_mask(noisy, config)
    if keep.all():  # the common case without range or blind spots: nothing to move
        return noisy, starts
    kept_before = np.zeros(len(keep) + 1, dtype=np.int64)
    np.cumsum(keep, out=kept_before[1:])
    return np.ascontiguousarray(noisy[keep]), kept_before[starts]


class SwarmController:
    """Visual + augmented control of N agents; every command selects agents by a boolean mask
    (N,), a list of 0-based indices, or None for all of them.

    `rng` (the caller's, seeded) draws the observation noise and the self-propulsion
    direction at zero speed. `max_accel` (m/s²) clamps every output.
    """

    def __init__(
        self,
        controller: ControllerConfig,
        observation: ObservationConfig,
        n: int,
        max_accel: float,
        rng: np.random.Generator,
    ) -> None:
        self.controller = controller
        self.observation = observation
        self.n = n
        self.rng = rng
        self.augmented = AugmentedController(controller, n, max_accel)
        self.active: BoolArray = np.ones(n, dtype=bool)
        # What the last step saw and asked for (for status reports and logs).
        self.seen_counts: IntArray = np.zeros(n, dtype=np.int64)
        self.visual_world: FloatArray = np.zeros((n, 3))
        # Steps whose output was not finite (bad own state), per agent: output zero instead.
        self.non_finite_steps: IntArray = np.zeros(n, dtype=np.int64)

    @property
    def heading_rates(self) -> FloatArray:
        """The heading rate (rad/s, CCW) each agent should fly: the heading itself is free."""
        return np.full(self.n, self.observation.heading_rate)

    # ------------------------------------------------------------------ commands

    def set_target(self, selection: ArrayLike | None, position: ArrayLike) -> None:
        """Target position (m, W) for the selected agents: they become leaders."""
        self.augmented.set_target(selection, position)

    def set_direction(self, selection: ArrayLike | None, direction: ArrayLike) -> None:
        """Direction goal (unit vector, W) for the selected agents."""
        self.augmented.set_direction(selection, direction)

    def release(self, selection: ArrayLike | None) -> None:
        """Drop the selected agents' target or direction goal: they become followers."""
        self.augmented.release(selection)

    def set_speed(self, selection: ArrayLike | None, on: bool, target: float | None = None) -> None:
        """Self-propulsion on/off for the selected agents (optional new target speed, m/s)."""
        self.augmented.set_speed(selection, on, target)

    def set_active(self, selection: ArrayLike | None, on: bool) -> None:
        """Swarm controller on/off; an inactive agent outputs zero acceleration.

        Agents switched on from off start with fresh PID states.
        """
        mask = as_mask(selection, self.n)
        if on:
            self.augmented.reset(mask & ~self.active)
        self.active[mask] = on

    # ------------------------------------------------------------------ control step

    def step(
        self,
        positions: ArrayLike,
        velocities: ArrayLike,
        headings: ArrayLike,
        neighbour_positions: ArrayLike,
        starts: ArrayLike,
        dt: float,
    ) -> FloatArray:
        """World accelerations (N, 3), m/s², |a| <= max_accel; zero for inactive agents and
        for agents whose own state is not finite (counted in `non_finite_steps`).

        positions (N, 3) m, velocities (N, 3) m/s, headings (N,) rad (CCW from east), all W;
        neighbour_positions (T, 3) world m with CSR starts (N+1,); dt s since the last step.
        """
        p = np.asarray(positions, dtype=float).reshape(self.n, 3)
        v = np.asarray(velocities, dtype=float).reshape(self.n, 3)
        psi = np.asarray(headings, dtype=float).reshape(self.n)
        others = np.asarray(neighbour_positions, dtype=float).reshape(-1, 3)
        csr = np.asarray(starts, dtype=np.int64).reshape(self.n + 1)
        if self.n == 1:  # the onboard agent: one frame for all rows, a matrix product
            origin, heading = p[0], psi[0]
        else:
            owner = np.repeat(np.arange(self.n), np.diff(csr))
            origin, heading = p[owner], psi[owner]
        # A non-finite neighbour (bad input) is dropped by the view filter; rotating it first
        # makes inf * 0 = nan, which is expected and harmless here.
        with np.errstate(invalid="ignore"):
            offsets = world_to_local(others, origin, heading)
        seen, seen_starts = visible_neighbours(offsets, csr, self.observation, self.rng)
        c, o = self.controller, self.observation
        a_local = visual_accelerations_batch(
            seen,
            seen_starts,
            o.radius,
            o.resolution,
            c.s_rep,
            c.s_att,
            c.response,
        )
        self.seen_counts = seen_starts[1:] - seen_starts[:-1]
        self.visual_world = local_to_world_vector(a_local, psi[0] if self.n == 1 else psi)
        accel = self.augmented.step(self.visual_world, p, v, dt, self.rng)
        if not self.active.all():
            accel[~self.active] = 0.0
        finite = np.isfinite(accel).all(axis=1)
        if not finite.all():
            # A non-finite own state or dt: never command it, and forget the PID states it
            # poisoned so the agent recovers cleanly once its state is valid again.
            accel[~finite] = 0.0
            self.augmented.reset(~finite)
            self.non_finite_steps += ~finite
        return accel
