"""The augmented controller of spec/model.md section 4, vectorised over N agents.

    a_aug = S_vis a_vis + Σ_i S_i a_i,   then |a_aug| clamped to max_accel

Everything here is in the world frame W (ENU): positions in m, velocities in m/s,
accelerations in m/s². `a_vis` arrives already rotated from the agent's local frame into W.
The parts are small pure functions below; `AugmentedController` holds the per-agent state
(targets, direction goals, self-propulsion on/off, PID states) and sums the parts. The
simulator runs it for hundreds of agents at once, the onboard agent for N = 1: one code path.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from visswarm_fly.core.params import AltitudeBandConfig, ControllerConfig, SpeedConfig, WallsConfig
from visswarm_fly.core.pid import BoolArray, FloatArray, VectorPID, as_mask, clip_norm

# Below this speed (m/s) the turning limiter is off: the direction of v is too uncertain.
TURNING_MIN_SPEED = 0.1
# Below this speed (m/s) v has no direction: self-propulsion pushes along a random one.
STILL_SPEED = 1e-9


def drag(velocities: FloatArray, d: float) -> FloatArray:
    """a = -D v, (N, 3)."""
    return -d * velocities


def limit_turning(a_vis: FloatArray, velocities: FloatArray, k: float) -> FloatArray:
    """p + K (a_vis - p) with p = (v vᵀ/|v|²) a_vis, the part of a_vis along v.

    K = 1 leaves a_vis unchanged, K = 0 keeps only the part along v. Agents at
    |v| <= 0.1 m/s keep a_vis unchanged.
    """
    speed_sq = np.einsum("ij,ij->i", velocities, velocities)
    moving = speed_sq > TURNING_MIN_SPEED**2
    out = a_vis.copy()
    v = velocities[moving]
    along = (np.einsum("ij,ij->i", v, a_vis[moving]) / speed_sq[moving])[:, None] * v
    out[moving] = along + k * (a_vis[moving] - along)
    return out


def wall_repulsion(positions: FloatArray, walls: WallsConfig) -> FloatArray:
    """Push from the 6 faces of the walls box along their inward normals, (N, 3) in m/s².

    Each face pushes 0 at `reach` from it (inside the box), growing linearly to `gain`
    at the face, and `gain` beyond it (an agent outside the box is pushed back in).
    """
    lo = np.asarray(walls.min, dtype=float)
    hi = np.asarray(walls.max, dtype=float)
    from_low = np.clip(1.0 - (positions - lo) / walls.reach, 0.0, 1.0)
    from_high = np.clip(1.0 - (hi - positions) / walls.reach, 0.0, 1.0)
    return walls.gain * (from_low - from_high)


def altitude_band_error(z: FloatArray, band: AltitudeBandConfig) -> FloatArray:
    """Signed distance (m) from z (N,) back into [min, max]: + below, - above, 0 inside."""
    return np.where(z < band.min, band.min - z, np.where(z > band.max, band.max - z, 0.0))


def random_unit_vectors(count: int, rng: np.random.Generator) -> FloatArray:
    """`count` directions uniform on the unit sphere, (count, 3)."""
    vectors = rng.normal(size=(count, 3))
    norms = np.linalg.norm(vectors, axis=1, keepdims=True)
    return vectors / np.maximum(norms, 1e-12)


def propulsion_directions(velocities: FloatArray, rng: np.random.Generator) -> FloatArray:
    """v/|v| per agent, a random unit vector from `rng` where v = 0, (N, 3)."""
    speeds = np.linalg.norm(velocities, axis=1)
    still = speeds <= STILL_SPEED
    out = np.empty_like(velocities)
    out[~still] = velocities[~still] / speeds[~still, None]
    out[still] = random_unit_vectors(int(still.sum()), rng)
    return out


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
        band = config.altitude_band or AltitudeBandConfig()
        self.altitude_pid = VectorPID(n, 1, band.kp, band.ki, band.kd, band.max_accel)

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
        a_vis: FloatArray,
        positions: FloatArray,
        velocities: FloatArray,
        dt: float,
        rng: np.random.Generator,
    ) -> FloatArray:
        """a_aug (N, 3) in W, m/s², norm clamped to max_accel.

        a_vis: (N, 3) visual acceleration already in W; positions (N, 3) m and velocities
        (N, 3) m/s in W; dt: s since the previous step (PID integral and differences);
        rng: the random direction of self-propulsion at zero speed.
        """
        c = self.config
        a_vis = np.asarray(a_vis, dtype=float)
        p = np.asarray(positions, dtype=float)
        v = np.asarray(velocities, dtype=float)
        if c.turning is not None:
            a_vis = limit_turning(a_vis, v, c.turning)
        total = c.s_vis * a_vis + drag(v, c.drag)

        a_target = self.target_pid.update(
            self.targets - p, dt, measurement_rate=v, active=self.has_target
        )
        a_target[self.has_direction] = c.target.max * self.directions[self.has_direction]
        total += c.target.strength * a_target

        if self.speed_on.any():
            speeds = np.linalg.norm(v, axis=1)
            x = self.speed_pid.update(
                (self.speed_targets - speeds)[:, None],
                dt,
                measurement=speeds[:, None],
                active=self.speed_on,
            )
            total += self.speed.strength * x * propulsion_directions(v, rng)

        if c.walls is not None:
            total += c.walls.strength * wall_repulsion(p, c.walls)

        if c.altitude_band is not None:
            error = altitude_band_error(p[:, 2], c.altitude_band)
            outside = error != 0.0
            # Inside the band the PID is off and forgets its state, so it never fights the
            # vertical motion the swarm asks for there (no held integral, no damping).
            self.altitude_pid.reset(~outside)
            a_z = self.altitude_pid.update(
                error[:, None], dt, measurement_rate=v[:, 2:3], active=outside
            )
            total[:, 2] += c.altitude_band.strength * a_z[:, 0]

        return clip_norm(total, self.max_accel)
