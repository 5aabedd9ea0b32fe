"""The whole controller of one or many agents: what the simulator and the onboard agent call.

For N controlled agents sharing one ControllerConfig and ObservationConfig, one step is

    neighbour world positions --t_W→L--> offsets in each agent's L
        --noise, range, blind spots (as observation.neighbours_in_view)--> what it can see
        --render + react (kernels.observe_and_react)--> a_vis in L
        --Rz(ψ)--> a_vis in W --AugmentedController--> a_aug in W, |a_aug| <= max_accel

Everything up to a_vis in W is one compiled loop over agents (`see_and_react`), because at
N = 1 the numpy glue around the kernels cost twice the kernels themselves. Neighbour
positions are used only to draw each agent's picture, then thrown away (docs/model.md, section 2).
Neighbours come as CSR: agent i's neighbours are rows starts[i]:starts[i+1] of
`neighbour_positions` (world ENU, m). The onboard agent uses N = 1, the simulator N = all.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core import kernels
from visswarm_fly.core.augmented import AugmentedController, float_rows, float_vector
from visswarm_fly.core.observation import (
    _UVDAR_GAPS_ARRAY,
    VERTICAL_LIMIT,
    add_position_noise,
    check_resolution,
    visible_mask,
)
from visswarm_fly.core.params import ControllerConfig, ObservationConfig
from visswarm_fly.core.pid import BoolArray, FloatArray, as_mask
from visswarm_fly.core.visual import PARALLEL_MIN_AGENTS, response_code
from visswarm_fly.jit.compiler import njit, prange, thread_count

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
    (`SwarmController.step` does the same inside its compiled `see_and_react`.)
    """
    noisy = add_position_noise(offsets_local, config.noise_std, rng)
    keep = visible_mask(noisy, config)
    if keep.all():  # the common case without range or blind spots: nothing to move
        return noisy, starts
    kept_before = np.zeros(len(keep) + 1, dtype=np.int64)
    np.cumsum(keep, out=kept_before[1:])
    return np.ascontiguousarray(noisy[keep]), kept_before[starts]


# --------------------------------------------------------------------------- compiled step
# At N = 1 (the onboard agent) a dozen small numpy calls for the frames and the view filter
# cost more than drawing the picture, so the whole vision part of a step is one compiled
# loop per agent. The frame formulas are those of `frames.world_to_local` and
# `frames.local_to_world_vector` (tests/core/test_step_kernel.py checks that they agree),
# the view filter is `kernels.is_visible` itself, the drawing `kernels_render.render_neighbours`
# (via `kernels.observe_and_react`; numba's cache does not see edits to those files, see
# `kernels`).


@njit(cache=True)
def see_and_react(
    lo: int, hi: int,
    world: FloatArray, starts: IntArray, positions: FloatArray, headings: FloatArray,
    noise: FloatArray, seen: FloatArray, seen_counts: IntArray, out: FloatArray,
    radius: float, max_range: float, blind_spots: int, vertical_limit: float,
    gaps: FloatArray, sin_t: FloatArray, cos_t: FloatArray, cos_p: FloatArray, sin_p: FloatArray,
    s_rep: float, s_att: float, response: int, images: NDArray[np.uint8],
    lits: NDArray[np.int32],
) -> bool:
    """a_vis in W (m/s²) of agents lo..hi-1 into out, one after the other on images[0].

    Agent i: its neighbours world[starts[i]:starts[i+1]] (m, W) into its L,
    t_W→L(x) = Rz(-ψ)(x - p); plus noise[j] when noise has a row per neighbour (else it
    has none); kept when `kernels.is_visible`, compacted into seen[starts[i]:] (its count
    into seen_counts[i]); drawn and reacted to; the result rotated back into W by Rz(ψ).
    Returns False, computing nothing, when `starts` is not a CSR of len(world) rows for
    len(positions) agents. One function, not a wrapper around a per-agent one: every
    layer of compiled calls costs about a second of cold-start compilation.
    """
    if starts.shape[0] != positions.shape[0] + 1 or not kernels.starts_are_valid(
        starts, world.shape[0]
    ):
        return False
    img = images[0]
    lit = lits[0]
    noisy = noise.shape[0] > 0
    for i in range(lo, hi):
        px = positions[i, 0]
        py = positions[i, 1]
        pz = positions[i, 2]
        c = math.cos(-headings[i])
        s = math.sin(-headings[i])
        first = starts[i]
        m = first
        for j in range(first, starts[i + 1]):
            dx = world[j, 0] - px
            dy = world[j, 1] - py
            x = c * dx - s * dy
            y = s * dx + c * dy
            z = world[j, 2] - pz
            if noisy:
                x += noise[j, 0]
                y += noise[j, 1]
                z += noise[j, 2]
            if kernels.is_visible(x, y, z, max_range, blind_spots, vertical_limit, gaps):
                seen[m, 0] = x
                seen[m, 1] = y
                seen[m, 2] = z
                m += 1
        seen_counts[i] = m - first
        a = kernels.observe_and_react(
            seen, first, m, radius, sin_t, cos_t, cos_p, sin_p, s_rep, s_att, response, img, lit
        )
        c = math.cos(headings[i])
        s = math.sin(headings[i])
        out[i, 0] = c * a[0] - s * a[1]
        out[i, 1] = s * a[0] + c * a[1]
        out[i, 2] = a[2]
    return True


@njit(cache=True, parallel=True)
def see_and_react_parallel(
    lo: int, hi: int,
    world: FloatArray, starts: IntArray, positions: FloatArray, headings: FloatArray,
    noise: FloatArray, seen: FloatArray, seen_counts: IntArray, out: FloatArray,
    radius: float, max_range: float, blind_spots: int, vertical_limit: float,
    gaps: FloatArray, sin_t: FloatArray, cos_t: FloatArray, cos_p: FloatArray, sin_p: FloatArray,
    s_rep: float, s_att: float, response: int, images: NDArray[np.uint8],
    lits: NDArray[np.int32],
) -> bool:
    """`see_and_react` with agents lo..hi-1 cut into one contiguous block per scratch image,
    the blocks in parallel (each owns its image; agents write only their own rows)."""
    if starts.shape[0] != positions.shape[0] + 1 or not kernels.starts_are_valid(
        starts, world.shape[0]
    ):
        return False
    n = hi - lo
    n_blocks = images.shape[0]
    for b in prange(n_blocks):
        see_and_react(
            lo + b * n // n_blocks, lo + (b + 1) * n // n_blocks,
            world, starts, positions, headings, noise, seen, seen_counts, out,
            radius, max_range, blind_spots, vertical_limit, gaps, sin_t, cos_t, cos_p, sin_p,
            s_rep, s_att, response, images[b : b + 1], lits[b : b + 1],
        )
    return True


@njit(cache=True)
def zero_unusable_rows(accel: FloatArray, active: BoolArray, non_finite: BoolArray) -> int:
    """Zero the rows of inactive agents, then flag (in non_finite) and zero every other
    row that is not finite; returns how many were flagged."""
    count = 0
    for i in range(accel.shape[0]):
        bad = False
        if active[i]:
            bad = not (
                math.isfinite(accel[i, 0])
                and math.isfinite(accel[i, 1])
                and math.isfinite(accel[i, 2])
            )
            count += bad
        if bad or not active[i]:
            accel[i, 0] = 0.0
            accel[i, 1] = 0.0
            accel[i, 2] = 0.0
        non_finite[i] = bad
    return count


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
        # Everything of the compiled vision step that is fixed by the configs, checked here
        # once (the step runs at 30 Hz on every agent).
        h, w = check_resolution(observation.resolution)
        if not observation.radius >= 0.0:
            raise ValueError(f"radius must be >= 0, got {observation.radius}")
        try:
            blind_spots = kernels.BLIND_SPOT_CODES[observation.blind_spots]
        except KeyError:
            raise ValueError(f"unknown blind_spots {observation.blind_spots!r}") from None
        if observation.noise_std > 0.0 and rng is None:
            raise ValueError("noise_std > 0 needs a numpy.random.Generator")
        self._vision_args = (
            float(observation.radius),
            np.inf if observation.range is None else float(observation.range),
            blind_spots, VERTICAL_LIMIT, _UVDAR_GAPS_ARRAY, *kernels.pixel_tables(h, w),
            float(controller.s_rep), float(controller.s_att), response_code(controller.response),
        )
        if n < PARALLEL_MIN_AGENTS:
            self._see_and_react = see_and_react
            self._scratch = kernels.SCRATCH.get(h, w, 1)
        else:
            self._see_and_react = see_and_react_parallel
            self._scratch = kernels.SCRATCH.get(h, w, min(thread_count(), n))
        self._no_noise: FloatArray = np.zeros((0, 3))
        self._seen: FloatArray = np.zeros((0, 3))
        self._non_finite: BoolArray = np.zeros(n, dtype=bool)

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
        n = self.n
        p = float_rows(positions, n, 3)
        v = float_rows(velocities, n, 3)
        psi = float_vector(headings, n)
        others = float_rows(neighbour_positions, -1, 3)
        csr = np.ascontiguousarray(starts, dtype=np.int64).reshape(-1)
        noise_std = self.observation.noise_std
        noise = (
            self.rng.normal(0.0, noise_std, size=others.shape)
            if not noise_std <= 0.0  # as `add_position_noise`
            else self._no_noise
        )
        seen = self._seen  # scratch for the kept offsets, internal: reused between steps
        if seen.shape[0] < others.shape[0]:
            seen = self._seen = np.empty_like(others)
        seen_counts = np.empty(n, dtype=np.int64)
        visual_world = np.empty((n, 3))
        images, lits = self._scratch
        # A non-finite neighbour (bad input) is dropped by the view filter inside.
        if not self._see_and_react(
            0, n, others, csr, p, psi, noise, seen, seen_counts, visual_world,
            *self._vision_args, images, lits,
        ):
            raise ValueError("starts must be N + 1 row offsets rising from 0 to len(neighbours)")
        self.seen_counts = seen_counts
        self.visual_world = visual_world
        accel = self.augmented.step_rows(visual_world, p, v, dt, self.rng)
        non_finite = self._non_finite
        if zero_unusable_rows(accel, self.active, non_finite):
            # A non-finite own state or dt: never command it, and forget the PID states it
            # poisoned so the agent recovers cleanly once its state is valid again.
            self.augmented.reset(non_finite)
            self.non_finite_steps += non_finite
        return accel
