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

The per-agent arithmetic (`pid_step`, `measured_rate`) is numba-compiled: the augmented
controller calls it from its own compiled loop, and `VectorPID.update` from this one.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.jit.compiler import njit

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


@njit(cache=True)
def clip_norm_in_place(vector: FloatArray, max_norm: float) -> None:
    """Scale one vector (d,) down to norm `max_norm` when it is longer, keeping its direction."""
    norm_sq = 0.0
    for k in range(vector.shape[0]):
        norm_sq += vector[k] * vector[k]
    if norm_sq > max_norm * max_norm:
        scale = max_norm / math.sqrt(norm_sq)
        for k in range(vector.shape[0]):
            vector[k] *= scale


@njit(cache=True)
def measured_rate(
    value: FloatArray, previous: FloatArray, known: bool, dt: float, rate: FloatArray
) -> None:
    """One agent's d(measurement)/dt (d,) by difference with its kept previous value (0 when
    there is none: right after a reset), written to `rate`; keeps `value` in `previous`."""
    for k in range(value.shape[0]):
        rate[k] = (value[k] - previous[k]) / dt if known and dt > 0.0 else 0.0
        previous[k] = value[k]


@njit(cache=True)
def pid_step(
    error: FloatArray,
    rate: FloatArray,
    dt: float,
    integral: FloatArray,
    kp: float,
    ki: float,
    kd: float,
    max_norm: float,
    out: FloatArray,
) -> None:
    """One agent's PID step: out = kp e + ki ∫e dt - kd rate, norm clipped to `max_norm`.

    error, rate, integral, out: (d,). `integral` is updated in place, except while the
    output saturates and integrating would make it larger (conditional anti-windup).
    """
    d = error.shape[0]
    held_sq = 0.0
    grown_sq = 0.0
    for k in range(d):
        fixed = kp * error[k] - kd * rate[k]
        held = fixed + ki * integral[k]
        grown = held + ki * error[k] * dt
        held_sq += held * held
        grown_sq += grown * grown
    winding = grown_sq > max_norm * max_norm and grown_sq > held_sq
    for k in range(d):
        if not winding:
            integral[k] += error[k] * dt
        out[k] = kp * error[k] - kd * rate[k] + ki * integral[k]
    clip_norm_in_place(out, max_norm)


@njit(cache=True)
def _update_rows(
    errors: FloatArray,
    rates: FloatArray,
    dt: float,
    integral: FloatArray,
    active: BoolArray,
    kp: float,
    ki: float,
    kd: float,
    max_norm: float,
    out: FloatArray,
) -> None:
    for i in range(errors.shape[0]):
        if active[i]:
            pid_step(errors[i], rates[i], dt, integral[i], kp, ki, kd, max_norm, out[i])


@njit(cache=True)
def _difference_rows(
    values: FloatArray,
    previous: FloatArray,
    has_previous: BoolArray,
    active: BoolArray,
    dt: float,
    rates: FloatArray,
) -> None:
    for i in range(values.shape[0]):
        if active[i]:
            measured_rate(values[i], previous[i], has_previous[i], dt, rates[i])
            has_previous[i] = True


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
        error: ArrayLike,
        dt: float,
        *,
        measurement: ArrayLike | None = None,
        measurement_rate: ArrayLike | None = None,
        active: ArrayLike | None = None,
    ) -> FloatArray:
        """One control step; returns the outputs (N, dim), each row's norm clipped to `max_norm`.

        error: (N, dim) setpoint minus measurement. dt: seconds since the previous update.
        measurement_rate: (N, dim) d(measurement)/dt, used for the D term when given;
        otherwise measurement: (N, dim), differenced against the previous update's value.
        active: (N,) bool; inactive agents output zero and their state does not change.
        """
        errors = np.ascontiguousarray(error, dtype=np.float64).reshape(self.n, self.dim)
        mask = np.ones(self.n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        rates = np.zeros((self.n, self.dim))
        if measurement_rate is not None:
            rates = np.ascontiguousarray(measurement_rate, dtype=np.float64)
            rates = rates.reshape(self.n, self.dim)
        elif measurement is not None:
            values = np.ascontiguousarray(measurement, dtype=np.float64)
            values = values.reshape(self.n, self.dim)
            _difference_rows(values, self.previous, self.has_previous, mask, float(dt), rates)
        out = np.zeros((self.n, self.dim))
        _update_rows(
            errors, rates, float(dt), self.integral, mask,
            self.kp, self.ki, self.kd, self.max_norm, out,
        )
        return out
