"""A PID controller vectorised over N agents, and the norm clip every controller output gets.

Shapes: N agents, each with a `dim`-dimensional error (3 for a position error, 1 for a
speed or an altitude error). Units follow the error: an error in m (or m/s) gives an
output in m/s² once the gains carry the right units; the output norm is clipped per agent.

Derivative on measurement: the D term is `-kd * d(measurement)/dt`, never the derivative
of the error, so that moving the setpoint (a new target) gives no derivative kick. The
caller either passes the measurement's rate directly (a position's rate is the velocity,
which the agent knows better than a finite difference) or passes the measurement itself and
the PID differences it against the value it kept from the previous update.

Anti-windup by conditional integration: an agent whose output would be clipped keeps its
old integral unless integrating shrinks the output, so the integral never winds up while
the output is saturated but still unwinds as soon as the error changes sign.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def clip_norm(vectors: FloatArray, max_norm: float | FloatArray) -> FloatArray:
    """Scale every row of `vectors` (N, d) whose Euclidean norm exceeds `max_norm` down to it.

    `max_norm` is a scalar or one value per row (N,); rows within the limit are unchanged,
    and the direction of a clipped row is kept.
    """
    norms = np.linalg.norm(vectors, axis=1)
    limit = np.broadcast_to(np.asarray(max_norm, dtype=float), norms.shape)
    scale = np.ones_like(norms)
    over = norms > limit
    scale[over] = limit[over] / norms[over]
    return vectors * scale[:, None]


def as_mask(selection: ArrayLike | None, n: int) -> BoolArray:
    """A boolean mask (n,) from None (all), a boolean mask (n,) or a list of 0-based indices."""
    if selection is None:
        return np.ones(n, dtype=bool)
    array = np.asarray(selection)
    if array.dtype == np.bool_:
        if array.shape != (n,):
            raise ValueError(f"mask of shape {array.shape}, expected ({n},)")
        return array.copy()
    mask = np.zeros(n, dtype=bool)
    mask[array.astype(np.int64).reshape(-1)] = True
    return mask


class VectorPID:
    """N independent PIDs on `dim`-dimensional errors with one set of gains.

    State per agent: the integral of the error (N, dim) and the previous measurement
    (N, dim) with a flag saying whether it is valid (it is not after a reset, so the first
    update after a reset has no derivative term instead of a spike).
    """

    def __init__(self, n: int, dim: int, kp: float, ki: float, kd: float, max_norm: float) -> None:
        self.n = n
        self.dim = dim
        self.kp = float(kp)
        self.ki = float(ki)
        self.kd = float(kd)
        self.max_norm = float(max_norm)
        self.integral: FloatArray = np.zeros((n, dim))
        self.previous: FloatArray = np.zeros((n, dim))
        self.has_previous: BoolArray = np.zeros(n, dtype=bool)

    def reset(self, selection: ArrayLike | None = None) -> None:
        """Forget integral and previous measurement of the selected agents (all when None)."""
        mask = as_mask(selection, self.n)
        self.integral[mask] = 0.0
        self.previous[mask] = 0.0
        self.has_previous[mask] = False

    def update(
        self,
        error: FloatArray,
        dt: float,
        *,
        measurement: FloatArray | None = None,
        measurement_rate: FloatArray | None = None,
        active: BoolArray | None = None,
    ) -> FloatArray:
        """One control step; returns the outputs (N, dim), each row's norm clipped to `max_norm`.

        error: (N, dim) setpoint minus measurement. dt: seconds since the previous update.
        measurement_rate: (N, dim) d(measurement)/dt, used for the D term when given;
        otherwise measurement: (N, dim), differenced against the previous update's value.
        active: (N,) bool; inactive agents output zero and their state does not change.
        """
        error = np.asarray(error, dtype=float).reshape(self.n, self.dim)
        mask = np.ones(self.n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        rate = np.zeros((self.n, self.dim))
        if measurement_rate is not None:
            rate = np.asarray(measurement_rate, dtype=float).reshape(self.n, self.dim)
        elif measurement is not None:
            value = np.asarray(measurement, dtype=float).reshape(self.n, self.dim)
            known = mask & self.has_previous
            if dt > 0:
                rate[known] = (value[known] - self.previous[known]) / dt
            self.previous[mask] = value[mask]
            self.has_previous[mask] = True
        candidate = self.integral + error * dt
        fixed = self.kp * error - self.kd * rate
        held = np.linalg.norm(fixed + self.ki * self.integral, axis=1)
        grown = np.linalg.norm(fixed + self.ki * candidate, axis=1)
        # Conditional integration: where the output saturates, integrate only to unwind.
        winding = (grown > self.max_norm) & (grown > held)
        candidate[winding] = self.integral[winding]
        output = fixed + self.ki * candidate
        self.integral[mask] = candidate[mask]
        output[~mask] = 0.0
        return clip_norm(output, self.max_norm)
