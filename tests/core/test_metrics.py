"""Swarm metrics (docs/model.md, section 5): hand-computed values; all-pairs, candidate-list and k-d
tree paths against brute force (numpy) on random swarms up to 1000 agents; non-finite input."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from visswarm_fly.core import metrics
from visswarm_fly.core.metrics import (
    BRUTE_FORCE_MAX,
    Candidates,
    centre_of_mass,
    d_avgmin,
    d_min,
    metrics_and_close_pairs,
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
    """All pairs and candidate lists both agree with the obvious loops."""
    p = np.random.default_rng(seed).uniform(-10, 10, (n, 3))
    expected = brute_force_nearest(p)
    np.testing.assert_allclose(nearest_distances(p), expected, rtol=1e-12)
    assert pairs_closer_than(p, r) == brute_force_pairs(p, r)
    lists = candidate_lists(p, r + 0.5)
    np.testing.assert_allclose(nearest_distances(p, lists), expected, rtol=1e-12)
    assert pairs_closer_than(p, r, lists) == brute_force_pairs(p, r)


def test_bad_shapes_are_rejected() -> None:
    with pytest.raises(ValueError):
        d_min(np.zeros((4, 2)))
    with pytest.raises(ValueError):
        nearest_distances(LINE, candidate_lists(LINE[:3], 5.0))
    with pytest.raises(ValueError):
        trajectory_metrics(np.zeros((3, 4, 3)), np.zeros((3, 5, 3)))


def candidate_lists(p: np.ndarray, radius: float) -> Candidates:
    """Every pair within `radius`, both directions, as CSR over the rows of p."""
    n = len(p)
    pairs = cKDTree(p).query_pairs(radius, output_type="ndarray").astype(np.int64)
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    order = np.argsort(src * n + dst)
    starts = np.searchsorted(src[order], np.arange(n + 1)).astype(np.int64)
    return Candidates(dst[order], starts, radius)


def numpy_definitions(p: np.ndarray, v: np.ndarray) -> list[float]:
    """Spec section 5 written out in numpy: dmin, davgmin, P, v_swarm, |v_swarm|, COM."""
    full = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    np.fill_diagonal(full, np.inf)
    nearest = full.min(axis=1)
    speeds = np.linalg.norm(v, axis=1, keepdims=True)
    units = np.divide(v, speeds, out=np.zeros_like(v), where=speeds > 0.0)
    mean_v = v.mean(axis=0)
    return [
        nearest.min(), nearest.mean(), float(np.linalg.norm(units.mean(axis=0))),
        *mean_v, float(np.linalg.norm(mean_v)), *p.mean(axis=0),
    ]


def as_list(m: metrics.SwarmMetrics) -> list[float]:
    return [m.dmin, m.davgmin, m.polarization, *m.velocity, m.speed, *m.com]


@pytest.mark.parametrize("n", [2, 3, 8, 25, 64, 129, BRUTE_FORCE_MAX, BRUTE_FORCE_MAX + 1, 1000])
def test_every_path_gives_the_definitions_on_random_swarms(n: int) -> None:
    """All pairs (N <= BRUTE_FORCE_MAX), k-d tree (above, no lists) and candidate lists
    (any N) give the numpy definitions to 1e-12, and exactly the brute-force close pairs."""
    rng = np.random.default_rng(n)
    for trial in range(4):
        p = rng.uniform(-1, 1, size=(n, 3)) * rng.uniform(1, 8) * n ** (1 / 3)
        if trial % 2:
            p[:, 2] = 10.0  # planar
        v = rng.normal(size=(n, 3))
        v[rng.random(n) < 0.2] = 0.0  # hovering agents: zero unit vectors
        if trial == 2 and n > 3:
            p[1] = p[0]  # twins at distance 0
        expected = numpy_definitions(p, v)
        full = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
        i, j = np.nonzero(np.triu(full < 3.0, k=1))
        expected_pairs = set(zip(i.tolist(), j.tolist(), strict=True))
        for lists in (None, candidate_lists(p, 3.5), candidate_lists(p, 15.25)):
            now, close = metrics_and_close_pairs(p, v, 3.0, lists)
            np.testing.assert_allclose(as_list(now), expected, rtol=1e-12, atol=1e-12)
            assert {(int(a), int(b)) for a, b in close.tolist()} == expected_pairs
            assert all(a < b for a, b in close.tolist())
            np.testing.assert_allclose(as_list(swarm_metrics(p, v, lists)), as_list(now))


def test_same_input_same_bits() -> None:
    rng = np.random.default_rng(5)
    p, v = rng.normal(size=(700, 3)) * 20.0, rng.normal(size=(700, 3))
    for lists in (None, candidate_lists(p, 10.0)):
        a, b = swarm_metrics(p, v, lists), swarm_metrics(p.copy(), v.copy(), lists)
        assert np.array(as_list(a)).tobytes() == np.array(as_list(b)).tobytes()


def test_candidate_lists_that_miss_an_agent_far_away_still_find_its_nearest() -> None:
    p = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [50.0, 0.0, 0.0], [80.0, 0.0, 0.0]])
    now, close = metrics_and_close_pairs(p, np.zeros((4, 3)), 3.0, candidate_lists(p, 5.0))
    # agents 2 and 3 have no candidates within 5 m: searched in full (30 m apart)
    assert now.dmin == 1.0 and now.davgmin == (1.0 + 1.0 + 30.0 + 30.0) / 4
    assert close.tolist() == [[0, 1]]


def test_lists_narrower_than_the_bar_are_not_trusted_for_pairs() -> None:
    p = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [9.0, 0.0, 0.0]])
    narrow = candidate_lists(p, 1.0)  # lists nothing, yet 0-1 are 2 m apart
    assert pairs_closer_than(p, 3.0, narrow) == {(0, 1)}
    np.testing.assert_allclose(nearest_distances(p, narrow), [2.0, 2.0, 7.0])


@pytest.mark.parametrize("n", [4, 5, 40, 64, 700])
def test_non_finite_input_gives_nan_never_raises(n: int) -> None:
    """A nan/inf position: every distance metric nan, close pairs still found among the
    finite agents; a nan/inf velocity: polarization nan; means follow IEEE arithmetic."""
    rng = np.random.default_rng(n)
    p = rng.uniform(-1, 1, (n, 3)) * 3.0 * n ** (1 / 3)
    p[n - 1] = p[0] + [1.0, 0.0, 0.0]  # a close pair of finite agents
    v = rng.normal(size=(n, 3))
    p[1, 0] = np.nan
    p[2, 2] = np.inf
    finite = np.isfinite(p).all(axis=1)
    good = np.flatnonzero(finite)
    full = np.linalg.norm(p[good][:, None] - p[good][None], axis=-1)
    i, j = np.nonzero(np.triu(full < 3.0, k=1))
    expected_pairs = {(int(good[a]), int(good[b])) for a, b in zip(i, j, strict=True)}
    for lists in (None, Candidates(np.zeros(0, np.int64), np.zeros(n + 1, np.int64), 10.0)):
        now, close = metrics_and_close_pairs(p, v, 3.0, lists)
        assert math.isnan(now.dmin) and math.isnan(now.davgmin)
        assert np.isnan(nearest_distances(p, lists)).all()
        assert {(int(a), int(b)) for a, b in close.tolist()} == expected_pairs
        assert (0, n - 1) in expected_pairs
        assert pairs_closer_than(p, 3.0, lists) == expected_pairs
        assert not math.isnan(now.polarization)
        assert math.isnan(now.com[0])
    v[3 % n, 1] = np.inf
    assert math.isnan(polarization(v))
    assert math.isnan(swarm_metrics(p, v).polarization)
    assert swarm_velocity(v)[1] == np.inf and swarm_speed(v) == np.inf
    v[0, 0] = np.nan
    assert math.isnan(polarization(v)) and math.isnan(swarm_velocity(v)[0])
    two = swarm_metrics([[0.0, 0, 0], [np.nan, 0, 0]], [[1.0, 0, 0], [1.0, 0, 0]])
    assert math.isnan(two.dmin) and two.polarization == 1.0
