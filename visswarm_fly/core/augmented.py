"""The augmented controller of docs/model.md section 4, vectorised over N agents.

    a_aug = S_vis a_vis + Σ_i S_i a_i,   then |a_aug| clamped to max_accel

Everything here is in the world frame W (ENU): positions in m, velocities in m/s,
accelerations in m/s². `a_vis` arrives already rotated from the agent's local frame into W.
The parts are small pure functions below, one agent each; `_control_agents` sums them for
every agent; `AugmentedController` holds the per-agent state (targets, direction goals,
self-propulsion on/off, PID states) and the commands that change it. The simulator runs it
for hundreds of agents at once, the onboard agent for N = 1: one code path.

The parts and the sum are numba-compiled: in numpy, the dozens of tiny array operations of
one agent's step cost ~90 µs on the 2-core machine, compiled ~3.5 µs, most of it the
Python -> numba call itself (the onboard budget for observation + control is 25 µs).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from visswarm_fly.core.params import AltitudeBandConfig, ControllerConfig, SpeedConfig
from visswarm_fly.core.pid import (
    BoolArray,
    FloatArray,
    VectorPID,
    as_mask,
    clip_norm_in_place,
    measured_rate,
    pid_step,
)
from visswarm_fly.jit.compiler import njit

# Below this speed (m/s) the turning limiter is off: the direction of v is too uncertain.
TURNING_MIN_SPEED = 0.1
# At or below this speed (m/s) v has no direction: self-propulsion pushes along a random one.
STILL_SPEED = 1e-9


# --------------------------------------------------------------------------- the parts
# One agent each (3-vectors in W), compiled: the loop over agents is in `_control_agents`.


@njit(cache=True)
def limit_turning(a_vis: FloatArray, v: FloatArray, k: float) -> FloatArray:
    """p + K (a_vis - p) with p = (v vᵀ/|v|²) a_vis, the part of a_vis along v.

    K = 1 leaves a_vis unchanged, K = 0 keeps only the part along v. At |v| <= 0.1 m/s
    the limiter is off and a_vis comes back unchanged.
    """
    out = a_vis.copy()
    speed_sq = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    if speed_sq > TURNING_MIN_SPEED * TURNING_MIN_SPEED:
        along = (v[0] * a_vis[0] + v[1] * a_vis[1] + v[2] * a_vis[2]) / speed_sq
        for axis in range(3):
            p = along * v[axis]
            out[axis] = p + k * (a_vis[axis] - p)
    return out


@njit(cache=True)
def wall_push(
    p: FloatArray, lo: FloatArray, hi: FloatArray, reach: float, gain: float
) -> FloatArray:
    """Push (m/s²) from the 6 faces of the box [lo, hi] along their inward normals.

    Each face pushes 0 at `reach` (m) from it inside the box, growing linearly to `gain`
    at the face, and `gain` beyond it (an agent outside the box is pushed back in).
    """
    push = np.zeros(3)
    for axis in range(3):
        from_low = min(max(1.0 - (p[axis] - lo[axis]) / reach, 0.0), 1.0)
        from_high = min(max(1.0 - (hi[axis] - p[axis]) / reach, 0.0), 1.0)
        push[axis] = gain * (from_low - from_high)
    return push


@njit(cache=True)
def altitude_band_error(z: float, z_min: float, z_max: float) -> float:
    """Signed distance (m) from z back into [z_min, z_max]: + below, - above, 0 inside."""
    if z < z_min:
        return z_min - z
    if z > z_max:
        return z_max - z
    return 0.0


def float_rows(values: ArrayLike, n: int, width: int = 3) -> FloatArray:
    """`values` as a C-contiguous float64 array (n, width) (n = -1: any number of rows).

    Returned as is when it already is one, the case of every control step: the conversion
    and reshape calls alone would cost about a microsecond per array.
    """
    if (
        isinstance(values, np.ndarray)
        and values.dtype == np.float64
        and values.ndim == 2
        and values.shape[1] == width
        and (n < 0 or values.shape[0] == n)
        and values.flags.c_contiguous
    ):
        return values
    return np.ascontiguousarray(np.asarray(values, dtype=np.float64).reshape(n, width))


def float_vector(values: ArrayLike, n: int) -> FloatArray:
    """`values` as a C-contiguous float64 array (n,), as is when it already is one."""
    if (
        isinstance(values, np.ndarray)
        and values.dtype == np.float64
        and values.shape == (n,)
        and values.flags.c_contiguous
    ):
        return values
    return np.ascontiguousarray(np.asarray(values, dtype=np.float64).reshape(n))


def random_unit_vectors(count: int, rng: np.random.Generator) -> FloatArray:
    """`count` directions uniform on the unit sphere, (count, 3)."""
    vectors = rng.normal(size=(count, 3))
    norms = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.asarray(vectors / np.maximum(norms, 1e-12))


# --------------------------------------------------------------------------- the sum


@njit(cache=True)
def _control_agents(
    a_vis: FloatArray, p: FloatArray, v: FloatArray, dt: float, out: FloatArray,
    still: BoolArray, still_dirs: FloatArray,
    targets: FloatArray, has_target: BoolArray, directions: FloatArray,
    has_direction: BoolArray, target_integral: FloatArray,
    speed_on: BoolArray, speed_targets: FloatArray,
    speed_integral: FloatArray, speed_previous: FloatArray, speed_has_previous: BoolArray,
    band_integral: FloatArray, walls_lo: FloatArray, walls_hi: FloatArray,
    base: FloatArray, target_gains: FloatArray, speed_gains: FloatArray,
    walls: FloatArray, band: FloatArray,
) -> None:
    """a_aug = S_vis a_vis + Σ S_i a_i for every agent, clamped to max_accel, into `out`.

    PID states are updated in place. `still` (N,) marks the agents with self-propulsion on
    and no speed, pushed along still_dirs instead. The fixed numbers come packed in five
    small arrays (a numba call costs tens of ns per argument: 30 scalars cost more than one
    agent's arithmetic), unpacked by name first thing (layouts: `AugmentedController`'s
    `_fixed_args`): base [S_vis, D, K (< 0: limiter off), max_accel]; target_gains and
    speed_gains [kp, ki, kd, max, strength]; walls [on, reach, gain, strength];
    band [on, min, max, kp, ki, kd, max, strength].
    """
    s_vis, drag, turning, max_accel = base[0], base[1], base[2], base[3]
    t_kp, t_ki, t_kd = target_gains[0], target_gains[1], target_gains[2]
    t_max, t_strength = target_gains[3], target_gains[4]
    s_kp, s_ki, s_kd = speed_gains[0], speed_gains[1], speed_gains[2]
    s_max, s_strength = speed_gains[3], speed_gains[4]
    walls_on, w_reach, w_gain, w_strength = walls[0] != 0.0, walls[1], walls[2], walls[3]
    band_on, z_min, z_max = band[0] != 0.0, band[1], band[2]
    b_kp, b_ki, b_kd, b_max, b_strength = band[3], band[4], band[5], band[6], band[7]
    part = np.empty(3)
    error3 = np.empty(3)
    value = np.empty(1)
    rate = np.empty(1)
    error = np.empty(1)
    x = np.empty(1)
    for i in range(p.shape[0]):
        a = limit_turning(a_vis[i], v[i], turning) if turning >= 0.0 else a_vis[i]
        total = np.empty(3)
        for k in range(3):
            total[k] = s_vis * a[k] - drag * v[i, k]

        if has_target[i]:  # PID on e = p_target - p; the measurement's rate is v
            for k in range(3):
                error3[k] = targets[i, k] - p[i, k]
            pid_step(error3, v[i], dt, target_integral[i], t_kp, t_ki, t_kd, t_max, part)
            for k in range(3):
                total[k] += t_strength * part[k]
        elif has_direction[i]:  # constant push of norm M along the goal direction
            for k in range(3):
                total[k] += t_strength * t_max * directions[i, k]

        if speed_on[i]:  # PID on |v| toward the target speed, applied along v/|v|
            speed = math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
            value[0] = speed
            measured_rate(value, speed_previous[i], speed_has_previous[i], dt, rate)
            speed_has_previous[i] = True
            error[0] = speed_targets[i] - speed
            pid_step(error, rate, dt, speed_integral[i], s_kp, s_ki, s_kd, s_max, x)
            for k in range(3):
                along = still_dirs[i, k] if still[i] else v[i, k] / speed
                total[k] += s_strength * x[0] * along

        if walls_on:
            push = wall_push(p[i], walls_lo, walls_hi, w_reach, w_gain)
            for k in range(3):
                total[k] += w_strength * push[k]

        if band_on:
            error[0] = altitude_band_error(p[i, 2], z_min, z_max)
            if error[0] == 0.0:
                # Inside the band the PID is off and forgets its integral, so it never
                # fights the vertical motion the swarm asks for there.
                band_integral[i, 0] = 0.0
            else:
                rate[0] = v[i, 2]
                pid_step(error, rate, dt, band_integral[i], b_kp, b_ki, b_kd, b_max, x)
                total[2] += b_strength * x[0]

        clip_norm_in_place(total, max_accel)
        for k in range(3):
            out[i, k] = total[k]


class AugmentedController:
    """Spec section 4 for N agents sharing one ControllerConfig; outputs (N, 3) in W, m/s².

    A position target and a direction goal are exclusive per agent (setting one drops the
    other); both use the `target` gains (the direction goal is a constant acceleration of
    norm `target.max`, weighted by `target.strength`). Self-propulsion starts on for every
    agent when `config.speed` is given, off otherwise (then `set_speed(on=True)` uses the
    default SpeedConfig). Every change of target, direction, speed on/off or a `reset`
    resets the PID states of the agents concerned.
    """

    def __init__(self, config: ControllerConfig, n: int, max_accel: float) -> None:
        self.config = config
        self.n = n
        self.max_accel = float(max_accel)
        self.targets: FloatArray = np.zeros((n, 3))
        self.has_target: BoolArray = np.zeros(n, dtype=bool)
        self.directions: FloatArray = np.zeros((n, 3))
        self.has_direction: BoolArray = np.zeros(n, dtype=bool)
        self.speed: SpeedConfig = config.speed or SpeedConfig()
        self.speed_on: BoolArray = np.full(n, config.speed is not None)
        self.speed_targets: FloatArray = np.full(n, self.speed.target)
        gains = config.target
        self.target_pid = VectorPID(n, 3, gains.kp, gains.ki, gains.kd, gains.max)
        s = self.speed
        self.speed_pid = VectorPID(n, 1, s.kp, s.ki, s.kd, s.max)
        self._band = config.altitude_band or AltitudeBandConfig()
        b = self._band
        self.altitude_pid = VectorPID(n, 1, b.kp, b.ki, b.kd, b.max_accel)
        walls = config.walls
        self._walls_lo = np.array(walls.min if walls else (0.0, 0.0, 0.0), dtype=np.float64)
        self._walls_hi = np.array(walls.max if walls else (0.0, 0.0, 0.0), dtype=np.float64)
        self._walls = (walls.reach, walls.gain, walls.strength) if walls else (1.0, 0.0, 0.0)
        self._no_agents: BoolArray = np.zeros(n, dtype=bool)
        self._no_directions: FloatArray = np.zeros((n, 3))
        self._any_speed_on = bool(self.speed_on.any())
        # `_control_agents`' arguments after `still_dirs`: the gains never change and the
        # state arrays are only ever updated in place, so the tuple is built once.
        c, t, s, w, b = config, config.target, self.speed, self._walls, self._band
        turning = -1.0 if c.turning is None else c.turning
        self._fixed_args = (
            self.targets, self.has_target, self.directions, self.has_direction,
            self.target_pid.integral,
            self.speed_on, self.speed_targets,
            self.speed_pid.integral, self.speed_pid.previous, self.speed_pid.has_previous,
            self.altitude_pid.integral, self._walls_lo, self._walls_hi,
            np.array([c.s_vis, c.drag, turning, self.max_accel], dtype=np.float64),
            np.array([t.kp, t.ki, t.kd, t.max, t.strength], dtype=np.float64),
            np.array([s.kp, s.ki, s.kd, s.max, s.strength], dtype=np.float64),
            np.array([c.walls is not None, w[0], w[1], w[2]], dtype=np.float64),
            np.array([c.altitude_band is not None, b.min, b.max,
                      b.kp, b.ki, b.kd, b.max_accel, b.strength], dtype=np.float64),
        )

    # ------------------------------------------------------------------ commands

    def set_target(self, selection: ArrayLike | None, position: ArrayLike) -> None:
        """Give the selected agents (mask, 0-based indices, None = all) a target position (m, W)."""
        mask = as_mask(selection, self.n)
        self.targets[mask] = np.asarray(position, dtype=float)
        self.has_target[mask] = True
        self.has_direction[mask] = False
        self.target_pid.reset(mask)

    def set_direction(self, selection: ArrayLike | None, direction: ArrayLike) -> None:
        """Give the selected agents a direction goal along `direction` (normalised here, W)."""
        mask = as_mask(selection, self.n)
        d = np.asarray(direction, dtype=float)
        norm = np.linalg.norm(d, axis=-1, keepdims=True)
        if np.any(norm < 1e-12):
            raise ValueError("a direction goal needs a non-zero direction")
        self.directions[mask] = d / norm
        self.has_direction[mask] = True
        self.has_target[mask] = False
        self.target_pid.reset(mask)

    def release(self, selection: ArrayLike | None) -> None:
        """Drop target and direction goal of the selected agents: they become followers."""
        mask = as_mask(selection, self.n)
        self.has_target[mask] = False
        self.has_direction[mask] = False
        self.target_pid.reset(mask)

    def set_speed(self, selection: ArrayLike | None, on: bool, target: float | None = None) -> None:
        """Self-propulsion on/off for the selected agents, optionally a new target speed (m/s)."""
        mask = as_mask(selection, self.n)
        self.speed_on[mask] = on
        self._any_speed_on = bool(self.speed_on.any())
        if target is not None:
            self.speed_targets[mask] = float(target)
        self.speed_pid.reset(mask)

    def reset(self, selection: ArrayLike | None = None) -> None:
        """Reset every PID state of the selected agents (the controller was switched on)."""
        mask = as_mask(selection, self.n)
        self.target_pid.reset(mask)
        self.speed_pid.reset(mask)
        self.altitude_pid.reset(mask)

    # ------------------------------------------------------------------ control step

    def step(
        self,
        a_vis: ArrayLike,
        positions: ArrayLike,
        velocities: ArrayLike,
        dt: float,
        rng: np.random.Generator,
    ) -> FloatArray:
        """a_aug (N, 3) in W, m/s², norm clamped to max_accel.

        a_vis: (N, 3) visual acceleration already in W; positions (N, 3) m and velocities
        (N, 3) m/s in W; dt: s since the previous step (PID integral and differences);
        rng: the random direction of self-propulsion at zero speed.
        """
        n = self.n
        return self.step_rows(
            float_rows(a_vis, n), float_rows(positions, n), float_rows(velocities, n), dt, rng
        )

    def step_rows(
        self, a_vis: FloatArray, p: FloatArray, v: FloatArray, dt: float, rng: np.random.Generator
    ) -> FloatArray:
        """`step` for arguments already in kernel form: C-contiguous float64 (N, 3) each
        (see `float_rows`; SwarmController has converted them once for its own kernel)."""
        n = self.n
        still = self._no_agents
        still_dirs = self._no_directions
        if self._any_speed_on:
            still = self.speed_on & (np.einsum("ij,ij->i", v, v) <= STILL_SPEED**2)
            if still.any():
                still_dirs = np.zeros((n, 3))
                still_dirs[still] = random_unit_vectors(int(still.sum()), rng)
        out = np.empty((n, 3))
        _control_agents(a_vis, p, v, float(dt), out, still, still_dirs, *self._fixed_args)
        return out
