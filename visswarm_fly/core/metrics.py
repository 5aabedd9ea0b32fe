"""The swarm metrics of docs/model.md section 5, for one instant or a whole trajectory.

Inputs are positions (m) and velocities (m/s) in the world frame W: (N, 3) for one instant,
(T, N, 3) for a trajectory of T instants. Distances are centre to centre. With fewer than
two agents no pair exists and the distance metrics are NaN.

One implementation, compiled (numba), used by the simulator's every tick, the ground
station and the tests alike. Nearest distances and close pairs come from
- all pairs, up to `BRUTE_FORCE_MAX` agents;
- above that, the caller's `Candidates` when given (for every agent, every other agent
  within `radius` is listed, e.g. the simulator's neighbour pre-filter of the same
  instant: N·k instead of a tree), an agent with no candidate inside the radius being
  searched in full;
- otherwise a k-d tree (scipy's cKDTree).
All three give the same values (each distance is sqrt((dx² + dy²) + dz²) of the same pair).

Non-finite input (a diverged simulation, a bad pose that got through): it never raises.
One non-finite position makes every nearest distance, d_min and d_avgmin NaN; close pairs
are still found among the finite agents (a pair with an undefined distance is not closer
than anything). One non-finite velocity makes the polarization NaN. Swarm velocity, speed
and centre of mass are plain means and follow IEEE arithmetic (NaN or ±inf).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core.kernels_metrics import (
    all_finite,
    all_pairs,
    mean_rows,
    pairs_from_candidates,
    polarization_of,
    swarm_row,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Up to this many agents all pairs (N²/2 distances, ~0.4 ms at the top) beat building a tree.
BRUTE_FORCE_MAX = 600
# At and above this many agents, without candidate lists, the k-d tree is used.
KDTREE_MIN_AGENTS = BRUTE_FORCE_MAX + 1
# The safety bar of every scenario: no pair closer than this (m, centre to centre).
SAFETY_DISTANCE = 3.0


@dataclass(frozen=True)
class SwarmMetrics:
    """The metrics at one instant (m, m/s; vectors in W)."""

    dmin: float  # min over pairs i != j of d(i, j)
    davgmin: float  # mean over agents of the distance to the nearest other agent
    polarization: float  # |mean of v_i/|v_i||, a zero velocity counting as a zero vector
    velocity: FloatArray  # (3,) swarm velocity, mean of v_i
    speed: float  # |velocity|
    com: FloatArray  # (3,) centre of mass, mean of p_i


@dataclass(frozen=True)
class TrajectoryMetrics:
    """The metrics at every instant of a trajectory: arrays over T instants."""

    dmin: FloatArray  # (T,)
    davgmin: FloatArray  # (T,)
    polarization: FloatArray  # (T,)
    velocity: FloatArray  # (T, 3)
    speed: FloatArray  # (T,)
    com: FloatArray  # (T, 3)


@dataclass(frozen=True)
class Candidates:
    """CSR candidate lists over the rows of one instant: row i's candidates are
    `neighbours[starts[i]:starts[i+1]]` (row indices), and every row closer to i than
    `radius` (m) is among them (more may be listed; i itself is skipped)."""

    neighbours: IntArray  # (E,) int64
    starts: IntArray  # (n+1,) int64
    radius: float  # m


def _points(values: ArrayLike, what: str = "positions") -> FloatArray:
    a = np.ascontiguousarray(values, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{what} must have shape (N, 3), got {a.shape}")
    return a


def _kdtree(p: FloatArray, bar: float, want_pairs: bool) -> tuple[FloatArray, IntArray]:
    """Nearest distances and pairs closer than bar of finite positions p, by a k-d tree."""
    from scipy.spatial import cKDTree  # here: scipy costs ~0.2 s to import, few runs need it

    tree = cKDTree(p)
    # k=2: the nearest point is the agent itself (or a twin at distance 0, also right).
    _, index = tree.query(p, k=2)
    j = np.asarray(index[:, 1], dtype=np.int64)
    d = p - p[j]
    nearest = np.sqrt((d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2])
    if not want_pairs:
        return nearest, np.zeros((0, 2), dtype=np.int64)
    pairs = np.asarray(tree.query_pairs(bar, output_type="ndarray"), dtype=np.int64)
    pairs = np.sort(pairs.reshape(-1, 2), axis=1)
    d = p[pairs[:, 0]] - p[pairs[:, 1]]
    within = np.sqrt((d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2]) < bar
    pairs = pairs[within]  # query_pairs keeps d <= r; the bar is strict
    return nearest, pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _nearest_and_pairs(
    p: FloatArray, bar: float, candidates: Candidates | None, want_pairs: bool = True
) -> tuple[FloatArray, IntArray]:
    """(nearest distances (n,), pairs (k, 2) of rows i < j with d(i, j) < bar), n >= 2."""
    n = p.shape[0]
    if candidates is not None and len(candidates.starts) != n + 1:
        raise ValueError(f"candidate lists over {len(candidates.starts) - 1} rows, not {n}")
    want_pairs = want_pairs and bar > 0.0
    if not all_finite(p):
        finite = np.flatnonzero(np.isfinite(p).all(axis=1))
        pairs = np.zeros((0, 2), dtype=np.int64)
        if want_pairs and len(finite) >= 2:
            _, pairs = _nearest_and_pairs(np.ascontiguousarray(p[finite]), bar, None)
            pairs = finite[pairs]
        return np.full(n, np.nan), pairs
    usable = candidates is not None and bar < candidates.radius * (1.0 - 1e-9)
    if n > BRUTE_FORCE_MAX and not usable:
        return _kdtree(p, bar, want_pairs)
    nearest = np.empty(n)
    pairs = np.empty((n + 16, 2), dtype=np.int64)
    while True:
        if candidates is not None and usable:
            found = pairs_from_candidates(
                p,
                np.ascontiguousarray(candidates.neighbours, dtype=np.int64),
                np.ascontiguousarray(candidates.starts, dtype=np.int64),
                float(candidates.radius),
                bar,
                nearest,
                pairs,
            )
        else:
            found = all_pairs(p, bar, nearest, pairs)
        if found <= pairs.shape[0]:
            return nearest, pairs[:found]
        pairs = np.empty((found, 2), dtype=np.int64)


def metrics_and_close_pairs(
    positions: ArrayLike,
    velocities: ArrayLike,
    distance: float = SAFETY_DISTANCE,
    candidates: Candidates | None = None,
) -> tuple[SwarmMetrics, IntArray]:
    """Every metric of one instant and the close pairs, in one pass.

    positions (N, 3) m and velocities (N, 3) m/s in W, N >= 1; `candidates` (optional)
    over these rows. Returns (metrics, pairs (k, 2) of rows i < j with centres
    strictly closer than `distance` m).
    """
    p = _points(positions)
    v = _points(velocities, "velocities")
    n = p.shape[0]
    if n == 0 or v.shape[0] != n:
        raise ValueError(f"need N >= 1 positions and as many velocities, got {n}, {len(v)}")
    if n >= 2:
        nearest, pairs = _nearest_and_pairs(p, float(distance), candidates)
    else:
        nearest, pairs = np.full(1, np.nan), np.zeros((0, 2), dtype=np.int64)
    row = np.empty(10)
    swarm_row(p, v, nearest, row)
    values = row.tolist()
    now = SwarmMetrics(
        dmin=values[0],
        davgmin=values[1],
        polarization=values[2],
        velocity=row[3:6],
        speed=values[6],
        com=row[7:10],
    )
    return now, pairs


def swarm_metrics(
    positions: ArrayLike, velocities: ArrayLike, candidates: Candidates | None = None
) -> SwarmMetrics:
    """Every metric of one instant: positions (N, 3) m and velocities (N, 3) m/s in W."""
    return metrics_and_close_pairs(positions, velocities, -math.inf, candidates)[0]


def nearest_distances(positions: ArrayLike, candidates: Candidates | None = None) -> FloatArray:
    """min_{j != i} d(i, j) for every agent i, (N,) m; NaN for all when N < 2."""
    p = _points(positions)
    if len(p) < 2:
        return np.full(len(p), np.nan)
    return _nearest_and_pairs(p, -math.inf, candidates, want_pairs=False)[0]


def d_min(positions: ArrayLike, candidates: Candidates | None = None) -> float:
    """Minimal distance d_min = min_{i != j} d(i, j), m (NaN with fewer than two agents)."""
    nearest = nearest_distances(positions, candidates)
    return float(nearest.min()) if len(nearest) >= 2 else float("nan")


def d_avgmin(positions: ArrayLike, candidates: Candidates | None = None) -> float:
    """Average minimal distance (1/|I|) Σ_i min_{j != i} d(i, j), m (NaN below two agents)."""
    nearest = nearest_distances(positions, candidates)
    return float(nearest.mean()) if len(nearest) >= 2 else float("nan")


def polarization(velocities: ArrayLike) -> float:
    """P = (1/|I|) |Σ_i v_i/|v_i||, in [0, 1]; a zero velocity contributes a zero vector."""
    v = np.ascontiguousarray(velocities, dtype=np.float64).reshape(-1, 3)
    return float(polarization_of(v)) if len(v) else float("nan")


def swarm_velocity(velocities: ArrayLike) -> FloatArray:
    """v_swarm = (1/|I|) Σ_i v_i, (3,) m/s in W."""
    v = np.ascontiguousarray(velocities, dtype=np.float64).reshape(-1, 3)
    out = np.full(3, np.nan)
    if len(v):
        mean_rows(v, out)
    return out


def swarm_speed(velocities: ArrayLike) -> float:
    """|v_swarm|, m/s."""
    x, y, z = swarm_velocity(velocities).tolist()
    return math.sqrt((x * x + y * y) + z * z)


def centre_of_mass(positions: ArrayLike) -> FloatArray:
    """(1/|I|) Σ_i p_i, (3,) m in W (every agent weighs the same)."""
    p = _points(positions)
    out = np.full(3, np.nan)
    if len(p):
        mean_rows(p, out)
    return out


def pairs_closer_than(
    positions: ArrayLike, distance: float = SAFETY_DISTANCE, candidates: Candidates | None = None
) -> set[tuple[int, int]]:
    """Distinct pairs (i, j), i < j, 0-based, with centres strictly closer than `distance` m."""
    p = _points(positions)
    if len(p) < 2:
        return set()
    pairs = _nearest_and_pairs(p, float(distance), candidates)[1]
    return {(int(i), int(j)) for i, j in pairs.tolist()}


# ---------------------------------------------------------------- trajectories


def trajectory_metrics(positions: ArrayLike, velocities: ArrayLike) -> TrajectoryMetrics:
    """Every metric at every instant: positions and velocities (T, N, 3) -> arrays over T."""
    p = np.asarray(positions, dtype=np.float64)
    v = np.asarray(velocities, dtype=np.float64)
    if p.ndim != 3 or p.shape[2] != 3 or v.shape != p.shape or p.shape[1] == 0:
        raise ValueError(
            f"positions and velocities must both be (T, N, 3), N >= 1, got {p.shape}, {v.shape}"
        )
    frames = [swarm_metrics(p[t], v[t]) for t in range(len(p))]
    return TrajectoryMetrics(
        dmin=np.array([m.dmin for m in frames]),
        davgmin=np.array([m.davgmin for m in frames]),
        polarization=np.array([m.polarization for m in frames]),
        velocity=np.array([m.velocity for m in frames]).reshape(-1, 3),
        speed=np.array([m.speed for m in frames]),
        com=np.array([m.com for m in frames]).reshape(-1, 3),
    )


def pairs_ever_closer_than(
    positions: ArrayLike, distance: float = SAFETY_DISTANCE
) -> set[tuple[int, int]]:
    """Distinct pairs strictly closer than `distance` m at any instant of positions (T, N, 3)."""
    pairs: set[tuple[int, int]] = set()
    for frame in np.asarray(positions, dtype=np.float64):
        pairs |= pairs_closer_than(frame, distance)
    return pairs
