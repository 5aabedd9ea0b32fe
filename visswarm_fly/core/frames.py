"""Frames of docs/model.md section 1: world W (ENU), local L, spherical S, and NED at the edge.

W: x east, y north, z up. L: W rotated about z by the heading ψ, centred on the agent.
S: [r, θ, φ] with θ elevation and φ azimuth in L. NED and PX4 yaw appear only in adapters.
All functions accept a single vector (3,) or a stack (..., 3).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def rz(alpha: ArrayLike) -> FloatArray:
    """Rotation about z by `alpha` (rad, counter-clockwise), Rz(α) of docs/model.md.

    A scalar gives one (3, 3) matrix; an array of angles (...) gives a stack (..., 3, 3).
    """
    a = np.asarray(alpha, dtype=float)
    if a.ndim == 0:
        c, s = math.cos(float(a)), math.sin(float(a))
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    c, s = np.cos(a), np.sin(a)
    zero, one = np.zeros_like(a), np.ones_like(a)
    rows = [np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1)]
    return np.stack([*rows, np.stack([zero, zero, one], -1)], axis=-2)


def _rotate_z(v: FloatArray, alpha: ArrayLike) -> FloatArray:
    """Rz(alpha) v for vectors (..., 3); alpha a scalar or one angle per vector (...)."""
    a = np.asarray(alpha, dtype=float)
    if a.ndim == 0:  # one rotation for all: a matrix product is the cheapest
        return np.asarray(v @ rz(a).T)
    c, s = np.cos(a), np.sin(a)
    out = np.empty(np.broadcast_shapes(v.shape, (*a.shape, 3)))
    out[..., 0] = c * v[..., 0] - s * v[..., 1]
    out[..., 1] = s * v[..., 0] + c * v[..., 1]
    out[..., 2] = v[..., 2]
    return out


def world_to_local(x: ArrayLike, p_agent: ArrayLike, heading: ArrayLike) -> FloatArray:
    """t_W→L(x) = Rz(-ψ)(x - p_agent): world points (m) into the agent's local frame L.

    `p_agent` and `heading` broadcast against the points: one agent for all of them, or
    one agent position (..., 3) and heading (...) per point (the batched simulator).
    """
    d = np.asarray(x, dtype=float) - np.asarray(p_agent, dtype=float)
    return _rotate_z(d, -np.asarray(heading, dtype=float))


def local_to_world_vector(v: ArrayLike, heading: ArrayLike) -> FloatArray:
    """Rotate a free vector (an acceleration) from L into W: Rz(ψ) v (heading per vector or one)."""
    return _rotate_z(np.asarray(v, dtype=float), heading)


def cartesian_to_spherical(x: ArrayLike) -> FloatArray:
    """[x, y, z] -> [r, θ, φ] with θ ∈ [-π/2, π/2] elevation and φ ∈ [0, 2π) azimuth."""
    a = np.asarray(x, dtype=float)
    r = np.linalg.norm(a, axis=-1)
    theta = np.arctan2(a[..., 2], np.hypot(a[..., 0], a[..., 1]))
    phi = np.mod(np.arctan2(a[..., 1], a[..., 0]), 2 * np.pi)
    # mod of a tiny negative angle rounds to exactly 2π: fold it back into [0, 2π).
    phi = np.where(phi >= 2 * np.pi, 0.0, phi)
    return np.stack([r, theta, phi], axis=-1)


def spherical_to_cartesian(s: ArrayLike) -> FloatArray:
    """[r, θ, φ] -> [r cos θ cos φ, r cos θ sin φ, r sin θ]."""
    a = np.asarray(s, dtype=float)
    r, theta, phi = a[..., 0], a[..., 1], a[..., 2]
    return np.stack(
        [r * np.cos(theta) * np.cos(phi), r * np.cos(theta) * np.sin(phi), r * np.sin(theta)],
        axis=-1,
    )


def enu_to_ned(v: ArrayLike) -> FloatArray:
    """ENU (x east, y north, z up) -> NED (north, east, down): (y, x, -z)."""
    a = np.asarray(v, dtype=float)
    if a.shape == (3,):  # one vector (every tick, every pose): no stacking
        return np.array((a[1], a[0], -a[2]))
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


def ned_to_enu(v: ArrayLike) -> FloatArray:
    """NED (north, east, down) -> ENU (east, north, up): the same swap, its own inverse."""
    return enu_to_ned(v)


def wrap_angle(angle: float) -> float:
    """An angle in (-π, π]."""
    if math.isfinite(angle):  # Python's float % is numpy's remainder: fmod, the divisor's sign
        wrapped = float((angle + np.pi) % (2 * np.pi) - np.pi)
    else:  # nan, from numpy's remainder (which warns about ±inf)
        wrapped = float(np.mod(angle + np.pi, 2 * np.pi) - np.pi)
    return np.pi if wrapped == -np.pi else wrapped


def heading_to_yaw(heading: float) -> float:
    """ENU heading ψ (rad, CCW from east) -> PX4 yaw (rad, CW from north), in (-π, π]."""
    return wrap_angle(np.pi / 2 - heading)


def yaw_to_heading(yaw: float) -> float:
    """PX4 yaw (rad, CW from north) -> ENU heading ψ = π/2 - yaw, in (-π, π]."""
    return wrap_angle(np.pi / 2 - yaw)
