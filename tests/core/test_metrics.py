"""Swarm metrics (spec section 5): hand-computed values, the k-d tree path against brute force."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visswarm_fly.core import metrics
from visswarm_fly.core.metrics import (
    centre_of_mass,
    d_avgmin,
    d_min,
    nearest_distances,
    pairs_closer_than,
    pairs_ever_closer_than,
    polarization,
    swarm_metrics,
    swarm_speed,
    swarm_velocity,
    trajectory_metrics,
)

# Three agents on the x axis at 0, 3 and 7 m, one more at (0, 4, 0).
LINE = np.array([[0.0, 0, 0], [3.0, 0, 0], [7.0, 0, 0], [0.0, 4.0, 0]])


def test_hand_computed_distances() -> None:
    # nearest: agent 0 -> 3 (agent 1), 1 -> 3 (agent 0), 2 -> 4 (agent 1), 3 -> 4 (agent 0)
    np.testing.assert_allclose(nearest_distances(LINE), [3.0, 3.0, 4.0, 4.0])
    assert d_min(LINE) == 3.0
    assert d_avgmin(LINE) == pytest.approx(3.5)


def test_distances_are_undefined_for_a_single_agent() -> None:
    assert math.isnan(d_min([[1.0, 2.0, 3.0]]))
    assert math.isnan(d_avgmin([[1.0, 2.0, 3.0]]))


def test_polarization_hand_computed_and_zero_velocity_counts_as_zero() -> None:
    assert polarization([[1.0, 0, 0], [5.0, 0, 0]]) == pytest.approx(1.0)
    assert polarization([[1.0, 0, 0], [-2.0, 0, 0]]) == pytest.approx(0.0)
    assert polarization([[1.0, 0, 0], [0.0, 3.0, 0]]) == pytest.approx(math.sqrt(2) / 2)
    # (1/3) |(1,0,0) + (1,0,0) + 0| = 2/3: the still agent adds nothing but counts in |I|
    assert polarization([[2.0, 0, 0], [0.5, 0, 0], [0.0, 0, 0]]) == pytest.approx(2 / 3)
    assert polarization(np.zeros((4, 3))) == 0.0


def test_swarm_velocity_speed_and_centre_of_mass() -> None:
    v = np.array([[1.0, 2.0, 0.0], [3.0, -2.0, 4.0]])
    np.testing.assert_allclose(swarm_velocity(v), [2.0, 0.0, 2.0])
    assert swarm_speed(v) == pytest.approx(math.sqrt(8))
    np.testing.assert_allclose(centre_of_mass(LINE), [2.5, 1.0, 0.0])


def test_one_instant_bundle() -> None:
    v = np.array([[1.0, 0, 0]] * 4)
    m = swarm_metrics(LINE, v)
    assert (m.dmin, m.davgmin, m.polarization, m.speed) == pytest.approx((3.0, 3.5, 1.0, 1.0))
    np.testing.assert_allclose(m.velocity, [1.0, 0, 0])
    np.testing.assert_allclose(m.com, [2.5, 1.0, 0.0])


def test_trajectory_metrics_equal_the_instant_ones_at_every_time() -> None:
    rng = np.random.default_rng(0)
    p = rng.uniform(-10, 10, (6, 9, 3))
    v = rng.normal(size=(6, 9, 3))
    v[2, 3] = 0.0
    traj = trajectory_metrics(p, v)
    for t in range(6):
        m = swarm_metrics(p[t], v[t])
        assert traj.dmin[t] == pytest.approx(m.dmin)
        assert traj.davgmin[t] == pytest.approx(m.davgmin)
        assert traj.polarization[t] == pytest.approx(m.polarization)
        assert traj.speed[t] == pytest.approx(m.speed)
        np.testing.assert_allclose(traj.velocity[t], m.velocity)
        np.testing.assert_allclose(traj.com[t], m.com)


def test_pairs_closer_than_is_strict_and_distinct() -> None:
    assert pairs_closer_than(LINE, 3.0) == set()  # exactly 3 m is not closer than 3 m
    assert pairs_closer_than(LINE, 3.5) == {(0, 1)}
    assert pairs_closer_than(LINE, 4.5) == {(0, 1), (1, 2), (0, 3)}


def test_pairs_ever_closer_than_unions_over_time() -> None:
    moved = LINE.copy()
    moved[2, 0] = 5.0  # 2 m from agent 1, 5 m from agent 0
    frames = np.array([LINE, moved])
    assert pairs_ever_closer_than(frames, 3.0) == {(1, 2)}


def brute_force_nearest(p: np.ndarray) -> np.ndarray:
    n = len(p)
    return np.array(
        [min(np.linalg.norm(p[i] - p[j]) for j in range(n) if j != i) for i in range(n)]
    )


def brute_force_pairs(p: np.ndarray, r: float) -> set[tuple[int, int]]:
    return {
        (i, j)
        for i, j in itertools.combinations(range(len(p)), 2)
        if np.linalg.norm(p[i] - p[j]) < r
    }


def test_kdtree_path_equals_brute_force_for_a_large_swarm() -> None:
    rng = np.random.default_rng(1)
    p = rng.uniform(-60, 60, (1000, 3))
    p[17] = p[400]  # twins: distance 0 for both
    tree = nearest_distances(p)
    assert len(p) >= metrics.KDTREE_MIN_AGENTS
    diffs = p[:, None, :] - p[None, :, :]
    full = np.linalg.norm(diffs, axis=-1)
    np.fill_diagonal(full, np.inf)
    np.testing.assert_allclose(tree, full.min(axis=1), rtol=1e-12)
    assert tree[17] == tree[400] == 0.0
    i, j = np.nonzero(np.triu(full < 3.0, k=1))
    assert pairs_closer_than(p, 3.0) == set(zip(i.tolist(), j.tolist(), strict=True))


@given(
    st.integers(2, 90),
    st.integers(0, 2**32 - 1),
    st.floats(0.5, 8.0),
)
def test_both_paths_equal_brute_force(n: int, seed: int, r: float) -> None:
    """Small N (matrix) and large N (k-d tree) both agree with the obvious loops."""
    p = np.random.default_rng(seed).uniform(-10, 10, (n, 3))
    np.testing.assert_allclose(nearest_distances(p), brute_force_nearest(p), rtol=1e-12)
    assert pairs_closer_than(p, r) == brute_force_pairs(p, r)


def test_bad_shapes_are_rejected() -> None:
    with pytest.raises(ValueError):
        d_min(np.zeros((4, 2)))
    with pytest.raises(ValueError):
        trajectory_metrics(np.zeros((3, 4, 3)), np.zeros((3, 5, 3)))
