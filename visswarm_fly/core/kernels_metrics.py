"""The swarm metrics' compiled kernels (`core.metrics` is their one caller): nearest
distances and close pairs over all pairs or candidate lists, polarization, means. Positions
in m, velocities in m/s, world frame W; each distance is sqrt((dx² + dy²) + dz²).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.jit.compiler import njit

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(cache=True)
def pair_distance(p: FloatArray, i: int, j: int) -> float:
    dx = p[i, 0] - p[j, 0]
    dy = p[i, 1] - p[j, 1]
    dz = p[i, 2] - p[j, 2]
    return math.sqrt((dx * dx + dy * dy) + dz * dz)


@njit(cache=True)
def all_finite(a: FloatArray) -> bool:
    for i in range(a.shape[0]):
        for k in range(3):
            if not math.isfinite(a[i, k]):
                return False
    return True


@njit(cache=True)
def add_pair(pairs: IntArray, found: int, i: int, j: int) -> int:
    if found < pairs.shape[0]:  # past the end only counted: the caller retries bigger
        pairs[found, 0] = i
        pairs[found, 1] = j
    return found + 1


@njit(cache=True)
def all_pairs(p: FloatArray, bar: float, nearest: FloatArray, pairs: IntArray) -> int:
    """nearest[i] = min_j d(i, j); pairs (i < j) with d < bar; returns their count."""
    n = p.shape[0]
    nearest[:] = np.inf
    found = 0
    for i in range(n):
        for j in range(i + 1, n):
            d = pair_distance(p, i, j)
            if d < nearest[i]:
                nearest[i] = d
            if d < nearest[j]:
                nearest[j] = d
            if d < bar:
                found = add_pair(pairs, found, i, j)
    return found


@njit(cache=True)
def pairs_from_candidates(
    p: FloatArray,
    neighbours: IntArray,
    starts: IntArray,
    radius: float,
    bar: float,
    nearest: FloatArray,
    pairs: IntArray,
) -> int:
    """As `all_pairs` over the candidate lists (bar below the radius)."""
    n = p.shape[0]
    found = 0
    # A nearest distance this close to the radius may have a missing twin just outside
    # the lists' own (squared, rounded) range test: such an agent is searched in full.
    sure = radius * (1.0 - 1e-9)
    for i in range(n):
        best = np.inf
        for e in range(starts[i], starts[i + 1]):
            j = neighbours[e]
            if j == i:
                continue
            d = pair_distance(p, i, j)
            if d < best:
                best = d
            if d < bar and i < j:
                found = add_pair(pairs, found, i, j)
        if not best < sure:
            for j in range(n):
                if j != i:
                    d = pair_distance(p, i, j)
                    if d < best:
                        best = d
        nearest[i] = best
    return found


@njit(cache=True)
def polarization_of(v: FloatArray) -> float:
    """|mean of v_i/|v_i||; a zero velocity adds a zero vector, a non-finite one gives NaN."""
    n = v.shape[0]
    ux = uy = uz = 0.0
    for i in range(n):
        a, b, c = v[i, 0], v[i, 1], v[i, 2]
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
            return np.nan
        s = math.sqrt((a * a + b * b) + c * c)
        if s > 0.0:
            ux += a / s
            uy += b / s
            uz += c / s
    ux, uy, uz = ux / n, uy / n, uz / n
    return math.sqrt((ux * ux + uy * uy) + uz * uz)


@njit(cache=True)
def mean_rows(a: FloatArray, out: FloatArray) -> None:
    """out[:3] = mean over the rows of a (n, 3), n >= 1."""
    n = a.shape[0]
    x = y = z = 0.0
    for i in range(n):
        x += a[i, 0]
        y += a[i, 1]
        z += a[i, 2]
    out[0], out[1], out[2] = x / n, y / n, z / n


@njit(cache=True)
def swarm_row(p: FloatArray, v: FloatArray, nearest: FloatArray, out: FloatArray) -> None:
    """out = [dmin, davgmin, polarization, vx, vy, vz, speed, com_x, com_y, com_z] (n >= 1;
    nearest (n,) already filled, ignored below two agents)."""
    n = p.shape[0]
    if n >= 2:
        dmin = nearest[0]
        total = 0.0
        for i in range(n):
            dmin = min(dmin, nearest[i])
            total += nearest[i]
        out[0], out[1] = dmin, total / n
    else:
        out[0] = out[1] = np.nan
    out[2] = polarization_of(v)
    mean_rows(v, out[3:6])
    out[6] = math.sqrt((out[3] * out[3] + out[4] * out[4]) + out[5] * out[5])
    mean_rows(p, out[7:10])


# ---------------------------------------------------------------- the one instant


__all__ = [
    "add_pair",
    "all_finite",
    "all_pairs",
    "mean_rows",
    "pair_distance",
    "pairs_from_candidates",
    "polarization_of",
    "swarm_row",
]
