"""The run summary's percentiles in constant memory (agent/percentiles.py) against numpy's."""

from __future__ import annotations

import numpy as np
import pytest

from visswarm_fly.agent.percentiles import StreamingPercentiles


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_within_half_a_bin_of_numpy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ages = np.concatenate([rng.gamma(2.0, 0.03, 20_000), rng.uniform(0.0, 0.5, 500)])
    p = StreamingPercentiles(resolution=0.0005)
    for chunk in np.array_split(ages, 2000):  # a few values a tick, as the loop adds them
        p.add(chunk)
    assert p.count == ages.size
    for q in (0, 1, 50, 90, 99, 99.9, 100):
        got = p.percentile(q)
        assert got is not None and got == pytest.approx(np.percentile(ages, q), abs=0.00025)


def test_the_edges() -> None:
    p = StreamingPercentiles(resolution=0.001, limit=1.0)
    assert p.percentile(50) is None
    p.add([float("nan"), float("inf")])
    assert p.count == 0
    p.add([-0.2, 0.0105, 7.0])  # below 0: 0; beyond the limit: the limit
    assert p.count == 3
    assert p.percentile(0) == 0.0 and p.percentile(100) == 1.0
    assert p.percentile(50) == pytest.approx(0.010)
    p.add(0.3)  # one float: the loop's fast path, the same bins
    assert p.percentile(50) == pytest.approx((0.010 + 0.3) / 2)
    for one in (float("nan"), -1.0, 9.0):
        p.add(one)
    assert p.count == 6 and p.percentile(100) == 1.0 and p.percentile(0) == 0.0
