"""Neighbour lists: all pairs without a range, the k-d tree pre-filter with one."""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from visswarm_fly.sim.neighbours import NeighbourIndex


def _as_sets(neighbours: np.ndarray, starts: np.ndarray) -> list[set[int]]:
    return [set(neighbours[a:b].tolist()) for a, b in pairwise(starts)]


def test_all_pairs_gives_every_visible_agent_but_itself() -> None:
    p = np.random.default_rng(0).uniform(-50, 50, (6, 3))
    visible = np.array([True, True, False, True, True, True])
    index = NeighbourIndex(None)
    index.update(p, visible)
    agents = np.array([0, 2, 3, 5])
    observing = np.array([True, False, True, True])
    neighbours, starts = index.lists(agents, observing, ranged=False)
    assert _as_sets(neighbours, starts) == [{1, 3, 4, 5}, set(), {0, 1, 4, 5}, {0, 1, 3, 4}]


def test_range_prefilter_matches_brute_force() -> None:
    rng = np.random.default_rng(1)
    p = rng.uniform(-60, 60, (300, 3))
    visible = rng.random(300) > 0.1
    index = NeighbourIndex(15.0)
    index.update(p, visible)
    agents = np.arange(0, 300, 2)
    observing = visible[agents]
    neighbours, starts = index.lists(agents, observing, ranged=True)
    got = _as_sets(neighbours, starts)
    distance = np.linalg.norm(p[:, None] - p[None], axis=-1)
    for k, i in enumerate(agents):
        expected = set(np.flatnonzero((distance[i] <= 15.0) & visible).tolist()) - {int(i)}
        assert got[k] == (expected if observing[k] else set())
    # sorted by neighbour index within each observer: a deterministic order
    for a, b in pairwise(starts):
        assert np.all(np.diff(neighbours[a:b]) > 0)


def test_a_non_finite_position_is_in_nobody_s_range_and_does_not_raise() -> None:
    p = np.array([[0.0, 0, 0], [1.0, 0, 0], [np.nan, 0, 0], [2.0, np.inf, 0], [30.0, 0, 0]])
    index = NeighbourIndex(5.0)
    index.update(p, np.ones(5, dtype=bool))
    neighbours, starts = index.lists(np.arange(5), np.ones(5, dtype=bool), ranged=True)
    assert _as_sets(neighbours, starts) == [{1}, {0}, set(), set(), set()]


def test_csr_of_pairs_equals_an_argsort_of_both_directions() -> None:
    from visswarm_fly.sim.neighbours import _pairs_to_csr

    rng = np.random.default_rng(14)
    for n, e in ((1, 0), (2, 1), (7, 10), (50, 400), (300, 3000)):
        m = int(rng.integers(max(2, n // 2), n + 1)) if n >= 2 else n
        visible = np.sort(rng.choice(n, size=m, replace=False)).astype(np.int64)
        all_pairs = np.array([(i, j) for i in range(m) for j in range(i + 1, m)], dtype=np.int64)
        pairs = all_pairs[rng.permutation(len(all_pairs))[:e]] if len(all_pairs) else all_pairs
        pairs = np.ascontiguousarray(pairs.reshape(-1, 2))
        dst = np.empty(2 * len(pairs), dtype=np.int64)
        starts = np.empty(n + 1, dtype=np.int64)
        _pairs_to_csr(pairs, visible, n, dst, starts)
        src_all = np.concatenate([visible[pairs[:, 0]], visible[pairs[:, 1]]])
        dst_all = np.concatenate([visible[pairs[:, 1]], visible[pairs[:, 0]]])
        order = np.argsort(src_all * n + dst_all, kind="stable")
        assert np.array_equal(dst, dst_all[order])
        assert np.array_equal(
            starts, np.concatenate([[0], np.cumsum(np.bincount(src_all, minlength=n))])
        )
