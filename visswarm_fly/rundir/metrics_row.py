"""The metrics row of one instant in one compiled call (the per-tick fast path of RunWriter).

The definitions are those of `visswarm_fly.core.metrics` (spec section 5), and so are the
results, bit for bit: the sums run in numpy's order (a 1-D mean is numpy's pairwise sum
from 0.0; a mean over agents of an (N, 3) array is a running sum from 0.0 per column; a
3-vector norm is sqrt((x² + y²) + z²), the same as the k-d tree's distances), so that
metrics.csv, the summary and the triggers do not depend on which path computed them
(tests/sim/test_metrics_row.py compares the two on random swarms). numpy calls cost a few
microseconds each; `swarm_metrics` makes about twenty of them per tick.

Only the swarm speed |v_swarm| is left to the caller: numpy computes the norm of a whole
vector with BLAS's dot product, whose rounding is not reproducible here.

Nearest distances: all pairs below `BRUTE_FORCE_MAX` agents; above it either the caller's
candidate lists (`Candidates`: for every agent, every other agent within `radius` is
listed, e.g. the simulator's neighbour pre-filter of the same instant) or, without
them, the core's k-d tree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from visswarm_fly.core import metrics

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

BRUTE_FORCE_MAX = 600  # agents; all pairs (N²/2 distances) up to here, ~0.4 ms at the top
_PAIRWISE_BLOCK = 128  # numpy's PW_BLOCKSIZE


@dataclass(frozen=True)
class Candidates:
    """CSR lists over the rows of one instant: row i's candidates are
    `neighbours[starts[i]:starts[i+1]]` (row indices), and every row closer to i than
    `radius` (m) is among them."""

    neighbours: IntArray  # (E,) int64
    starts: IntArray  # (n+1,) int64
    radius: float  # m


@numba.njit(cache=True)
def _block_sum(a: FloatArray, lo: int, n: int) -> float:
    """numpy's pairwise_sum of a[lo:lo+n] for n <= its block size (8 running sums)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise_sum(a: FloatArray, n: int) -> float:
    """numpy's pairwise summation of a[:n] (loops_utils.h: pairwise_sum).

    numpy recurses: above the block size, sum(first n2) + sum(rest) with n2 = n/2 rounded
    down to a multiple of 8. The same tree walked with an explicit stack (numba's cache
    cannot reload a recursive function).
    """
    if n <= _PAIRWISE_BLOCK:
        return _block_sum(a, 0, n)
    depth = 64
    los = np.zeros(depth, dtype=np.int64)
    ns = np.zeros(depth, dtype=np.int64)
    stages = np.zeros(depth, dtype=np.int64)
    values = np.zeros(depth)
    sp = 1
    vp = 0
    los[0], ns[0] = 0, n
    while sp > 0:
        top = sp - 1
        lo, m = los[top], ns[top]
        if m <= _PAIRWISE_BLOCK:
            values[vp] = _block_sum(a, lo, m)
            vp += 1
            sp -= 1
            continue
        half = m // 2
        half -= half % 8
        if stages[top] == 0:
            stages[top] = 1
            los[sp], ns[sp], stages[sp] = lo, half, 0
            sp += 1
        elif stages[top] == 1:
            stages[top] = 2
            los[sp], ns[sp], stages[sp] = lo + half, m - half, 0
            sp += 1
        else:
            values[vp - 2] = values[vp - 2] + values[vp - 1]
            vp -= 1
            sp -= 1
    return values[0]


@numba.njit(cache=True)
def _distance(p: FloatArray, i: int, j: int) -> float:
    dx = p[i, 0] - p[j, 0]
    dy = p[i, 1] - p[j, 1]
    dz = p[i, 2] - p[j, 2]
    return math.sqrt((dx * dx + dy * dy) + dz * dz)


@numba.njit(cache=True)
def _add_pair(pairs: IntArray, found: int, i: int, j: int) -> int:
    if found < pairs.shape[0]:
        pairs[found, 0] = i
        pairs[found, 1] = j
    return found + 1


@numba.njit(cache=True)
def _nearest_all_pairs(p: FloatArray, safety: float, nearest: FloatArray, pairs: IntArray) -> int:
    n = p.shape[0]
    for i in range(n):
        nearest[i] = np.inf
    found = 0
    for i in range(n):
        for j in range(i + 1, n):
            d = _distance(p, i, j)
            if d < nearest[i]:
                nearest[i] = d
            if d < nearest[j]:
                nearest[j] = d
            if d < safety:
                found = _add_pair(pairs, found, i, j)
    return found


@numba.njit(cache=True)
def _nearest_candidates(
    p: FloatArray,
    neighbours: IntArray,
    starts: IntArray,
    radius: float,
    safety: float,
    nearest: FloatArray,
    pairs: IntArray,
) -> int:
    n = p.shape[0]
    found = 0
    # A nearest distance this close to the radius may have a missing twin just outside
    # the lists' own (squared, rounded) range test: that agent is searched in full.
    sure = radius * (1.0 - 1e-9)
    for i in range(n):
        best = np.inf
        for e in range(starts[i], starts[i + 1]):
            j = neighbours[e]
            if j == i:
                continue
            d = _distance(p, i, j)
            if d < best:
                best = d
            if d < safety and i < j:
                found = _add_pair(pairs, found, i, j)
        if not best < sure:
            for j in range(n):
                if j != i:
                    d = _distance(p, i, j)
                    if d < best:
                        best = d
        nearest[i] = best
    return found


@numba.njit(cache=True)
def _all_finite(p: FloatArray, v: FloatArray) -> bool:
    for i in range(p.shape[0]):
        for k in range(3):
            if not (math.isfinite(p[i, k]) and math.isfinite(v[i, k])):
                return False
    return True


@numba.njit(cache=True)
def _swarm_row(p: FloatArray, v: FloatArray, nearest: FloatArray, out: FloatArray) -> None:
    """out = [dmin, davgmin, polarization, vx, vy, vz, com_x, com_y, com_z] (n >= 1)."""
    n = p.shape[0]
    if n >= 2:
        dmin = np.inf
        for i in range(n):
            if nearest[i] < dmin:
                dmin = nearest[i]
        out[0] = dmin
        out[1] = (0.0 + _pairwise_sum(nearest, n)) / n
    else:
        out[0] = np.nan
        out[1] = np.nan
    ux = uy = uz = 0.0
    vx = vy = vz = 0.0
    cx = cy = cz = 0.0
    for i in range(n):
        a, b, c = v[i, 0], v[i, 1], v[i, 2]
        s = math.sqrt((a * a + b * b) + c * c)
        if s > 0.0:
            ux += a / s
            uy += b / s
            uz += c / s
        else:
            ux += 0.0
            uy += 0.0
            uz += 0.0
        vx += a
        vy += b
        vz += c
        cx += p[i, 0]
        cy += p[i, 1]
        cz += p[i, 2]
    mx, my, mz = ux / n, uy / n, uz / n
    out[2] = math.sqrt((mx * mx + my * my) + mz * mz)
    out[3], out[4], out[5] = vx / n, vy / n, vz / n
    out[6], out[7], out[8] = cx / n, cy / n, cz / n


class MetricsRow:
    """Reusable scratch for `compute`: the metrics of one instant, and its close pairs."""

    def __init__(self, safety: float = metrics.SAFETY_DISTANCE) -> None:
        self.safety = safety
        self._nearest: FloatArray = np.zeros(0)
        self._pairs: IntArray = np.zeros((64, 2), dtype=np.int64)
        self.values: FloatArray = np.zeros(9)

    def compute(
        self, positions: FloatArray, velocities: FloatArray, candidates: Candidates | None = None
    ) -> tuple[FloatArray, float, IntArray]:
        """Metrics of positions/velocities (n, 3) float64 C-contiguous, n >= 1 (m, m/s, W).

        Returns (values [dmin, davgmin, polarization, vx, vy, vz, com_x, com_y, com_z]
        (a view, overwritten by the next call), swarm speed, close pairs (k, 2) of row
        indices i < j strictly closer than `safety`).
        """
        p, v = positions, velocities
        n = p.shape[0]
        if not _all_finite(p, v):
            return self._core(p, v)
        if self._nearest.shape[0] < n:
            self._nearest = np.zeros(max(n, 2 * self._nearest.shape[0]))
        nearest = self._nearest[:n]
        found = 0
        if n >= 2:
            usable = candidates is not None and candidates.radius > self.safety
            if n <= BRUTE_FORCE_MAX or usable:
                found = self._nearest_into(p, nearest, candidates if usable else None)
            else:
                nearest[:] = metrics.nearest_distances(p)
                close = sorted(metrics.pairs_closer_than(p, self.safety))
                pairs = np.array(close, dtype=np.int64).reshape(-1, 2)
                _swarm_row(p, v, nearest, self.values)
                return self.values, self._speed(), pairs
        _swarm_row(p, v, nearest, self.values)
        return self.values, self._speed(), self._pairs[:found]

    def _core(self, p: FloatArray, v: FloatArray) -> tuple[FloatArray, float, IntArray]:
        """`core.metrics` itself, for input with nan or inf (a bad pose of a real flight):
        its NaN propagation is what the summary has always shown."""
        now = metrics.swarm_metrics(p, v)
        self.values[:] = [now.dmin, now.davgmin, now.polarization, *now.velocity, *now.com]
        close: list[tuple[int, int]] = []
        if len(p) >= 2 and now.dmin < self.safety:
            close = sorted(metrics.pairs_closer_than(p, self.safety))
        return self.values, now.speed, np.array(close, dtype=np.int64).reshape(-1, 2)

    def _nearest_into(
        self, p: FloatArray, nearest: FloatArray, candidates: Candidates | None
    ) -> int:
        while True:
            if candidates is None:
                found = _nearest_all_pairs(p, self.safety, nearest, self._pairs)
            else:
                found = _nearest_candidates(
                    p,
                    candidates.neighbours,
                    candidates.starts,
                    float(candidates.radius),
                    self.safety,
                    nearest,
                    self._pairs,
                )
            if found <= self._pairs.shape[0]:
                return int(found)
            self._pairs = np.zeros((2 * found, 2), dtype=np.int64)

    def _speed(self) -> float:
        return float(np.linalg.norm(self.values[3:6]))


__all__ = ["BRUTE_FORCE_MAX", "Candidates", "MetricsRow"]
