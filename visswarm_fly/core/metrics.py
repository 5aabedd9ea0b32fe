"""The swarm metrics of spec/model.md section 5, for one instant or a whole trajectory.

Inputs are positions (m) and velocities (m/s) in the world frame W: (N, 3) for one instant,
(T, N, 3) for a trajectory of T instants. Distances are centre to centre. With fewer than
two agents no pair exists and the distance metrics are NaN.

Nearest-neighbour distances use a k-d tree (scipy's cKDTree) for large swarms and the
direct N × N distance matrix for small ones, where it is faster; both give the same values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]

# At and above this many agents the k-d tree beats the N × N distance matrix.
KDTREE_MIN_AGENTS = 64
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


def _points(positions: ArrayLike) -> FloatArray:
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {p.shape}")
    return p


def _pair_distances(p: FloatArray) -> FloatArray:
    """(N, N) centre distances with +inf on the diagonal (an agent is not its own neighbour)."""
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    return d


def nearest_distances(positions: ArrayLike) -> FloatArray:
    """min_{j != i} d(i, j) for every agent i, (N,) m; NaN for all when N < 2."""
    p = _points(positions)
    n = len(p)
    if n < 2:
        return np.full(n, np.nan)
    if n >= KDTREE_MIN_AGENTS:
        # k=2: the nearest point is the agent itself (or a twin at distance 0, also right).
        distances, _ = cKDTree(p).query(p, k=2)
        return np.asarray(distances[:, 1], dtype=np.float64)
    return np.asarray(_pair_distances(p).min(axis=1), dtype=np.float64)


def d_min(positions: ArrayLike) -> float:
    """Minimal distance d_min = min_{i != j} d(i, j), m (NaN with fewer than two agents)."""
    nearest = nearest_distances(positions)
    return float(nearest.min()) if len(nearest) >= 2 else float("nan")


def d_avgmin(positions: ArrayLike) -> float:
    """Average minimal distance (1/|I|) Σ_i min_{j != i} d(i, j), m (NaN below two agents)."""
    nearest = nearest_distances(positions)
    return float(nearest.mean()) if len(nearest) >= 2 else float("nan")


def polarization(velocities: ArrayLike) -> float:
    """P = (1/|I|) |Σ_i v_i/|v_i||, in [0, 1]; a zero velocity contributes a zero vector."""
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 3)
    if len(v) == 0:
        return float("nan")
    return float(_polarizations(v[None])[0])


def _polarizations(v: FloatArray) -> FloatArray:
    """Polarization of every instant of velocities (T, N, 3) -> (T,)."""
    speeds = np.linalg.norm(v, axis=-1, keepdims=True)
    units = np.divide(v, speeds, out=np.zeros_like(v), where=speeds > 0.0)
    return np.asarray(np.linalg.norm(units.mean(axis=-2), axis=-1), dtype=np.float64)


def swarm_velocity(velocities: ArrayLike) -> FloatArray:
    """v_swarm = (1/|I|) Σ_i v_i, (3,) m/s in W."""
    return np.asarray(np.asarray(velocities, dtype=np.float64).reshape(-1, 3).mean(axis=0))


def swarm_speed(velocities: ArrayLike) -> float:
    """|v_swarm|, m/s."""
    return float(np.linalg.norm(swarm_velocity(velocities)))


def centre_of_mass(positions: ArrayLike) -> FloatArray:
    """(1/|I|) Σ_i p_i, (3,) m in W (every agent weighs the same)."""
    return np.asarray(_points(positions).mean(axis=0))


def swarm_metrics(positions: ArrayLike, velocities: ArrayLike) -> SwarmMetrics:
    """Every metric of one instant: positions (N, 3) m and velocities (N, 3) m/s in W."""
    nearest = nearest_distances(positions)
    velocity = swarm_velocity(velocities)
    few = len(nearest) < 2
    return SwarmMetrics(
        dmin=float("nan") if few else float(nearest.min()),
        davgmin=float("nan") if few else float(nearest.mean()),
        polarization=polarization(velocities),
        velocity=velocity,
        speed=float(np.linalg.norm(velocity)),
        com=centre_of_mass(positions),
    )


def trajectory_metrics(positions: ArrayLike, velocities: ArrayLike) -> TrajectoryMetrics:
    """Every metric at every instant: positions and velocities (T, N, 3) -> arrays over T."""
    p = np.asarray(positions, dtype=np.float64)
    v = np.asarray(velocities, dtype=np.float64)
    if p.ndim != 3 or p.shape[2] != 3 or v.shape != p.shape:
        raise ValueError(
            f"positions and velocities must both be (T, N, 3), got {p.shape}, {v.shape}"
        )
    nearest = np.array([nearest_distances(frame) for frame in p]).reshape(len(p), -1)
    few = p.shape[1] < 2
    velocity = v.mean(axis=1)
    return TrajectoryMetrics(
        dmin=np.full(len(p), np.nan) if few else nearest.min(axis=1),
        davgmin=np.full(len(p), np.nan) if few else nearest.mean(axis=1),
        polarization=_polarizations(v),
        velocity=velocity,
        speed=np.linalg.norm(velocity, axis=1),
        com=p.mean(axis=1),
    )


def pairs_closer_than(
    positions: ArrayLike, distance: float = SAFETY_DISTANCE
) -> set[tuple[int, int]]:
    """Distinct pairs (i, j), i < j, 0-based, with centres strictly closer than `distance` m."""
    p = _points(positions)
    if len(p) >= KDTREE_MIN_AGENTS:
        # query_pairs keeps d <= r; the bar is strict, so drop the pairs exactly at it.
        candidates = cKDTree(p).query_pairs(distance, output_type="ndarray")
        i, j = candidates[:, 0], candidates[:, 1]
        close = np.linalg.norm(p[i] - p[j], axis=1) < distance
        i, j = i[close], j[close]
    else:
        i, j = np.nonzero(np.triu(_pair_distances(p) < distance, k=1))
    return {(int(a), int(b)) if a < b else (int(b), int(a)) for a, b in zip(i, j, strict=True)}


def pairs_ever_closer_than(
    positions: ArrayLike, distance: float = SAFETY_DISTANCE
) -> set[tuple[int, int]]:
    """Distinct pairs strictly closer than `distance` m at any instant of positions (T, N, 3)."""
    pairs: set[tuple[int, int]] = set()
    for frame in np.asarray(positions, dtype=np.float64):
        pairs |= pairs_closer_than(frame, distance)
    return pairs
