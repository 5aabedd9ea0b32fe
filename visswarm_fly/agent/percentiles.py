"""Percentiles of a whole run's timings in constant memory: a fixed-resolution histogram.

The agent's run summary gives percentiles of every loop period and of the age of every
neighbour pose it drew (about 270 a second with 9 peers at 30 Hz). Kept as lists of Python
floats, even bounded at 200 000, they grew the agent's memory by about 1 MB a minute for
the first 12 minutes of a flight. Here every value (s) is
counted in a bin of `resolution` s, allocated once: a percentile is the one numpy's
`np.percentile` (linear) gives for the values rounded to the nearest bin, so within
`resolution / 2` of it. Values at or beyond `limit` count as `limit`; negative ones as 0.

Pure: no clocks, no I/O.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


class StreamingPercentiles:
    """Counts of values (s) in bins `resolution` s wide from 0 to `limit` s."""

    def __init__(self, resolution: float = 0.0005, limit: float = 10.0) -> None:
        self.resolution = resolution
        self.limit = limit
        self._counts = np.zeros(round(limit / resolution) + 1, dtype=np.int64)
        self.count = 0

    def add(self, values: ArrayLike) -> None:
        """Count `values` (s; non-finite ones are left out)."""
        if isinstance(values, float):  # one a tick: no arrays
            self._add_each((values,))
            return
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        if v.size <= 16:  # a tick's few ages: one at a time costs less than the arrays
            self._add_each(v.tolist())
            return
        v = v[np.isfinite(v)]
        if v.size == 0:
            return
        bins = np.clip(np.rint(v / self.resolution), 0, len(self._counts) - 1).astype(np.int64)
        np.add.at(self._counts, bins, 1)
        self.count += int(v.size)

    def add_floats(self, values: list[float]) -> None:
        """`add` for a list of Python floats (s): counted as they are, without an array."""
        self._add_each(values)

    def _add_each(self, values: list[float] | tuple[float, ...]) -> None:
        counts, top, resolution = self._counts, len(self._counts) - 1, self.resolution
        for value in values:
            if math.isfinite(value):
                k = round(value / resolution)
                k = 0 if k < 0 else k  # min(max(k, 0), top), without the calls
                counts[top if top < k else k] += 1
                self.count += 1

    def percentile(self, q: float) -> float | None:
        """The q-th percentile (0-100, s), None without any value."""
        if self.count == 0:
            return None
        rank = q / 100.0 * (self.count - 1)
        low, high = int(np.floor(rank)), int(np.ceil(rank))
        cumulative = np.cumsum(self._counts)
        at = np.searchsorted(cumulative, [low, high], side="right") * self.resolution
        return float(at[0] + (at[1] - at[0]) * (rank - low))
