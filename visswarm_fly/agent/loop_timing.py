"""The timing of the agent's 30 Hz loop.

`LoopTiming` measures the loop: period mean and jitter (standard deviation), percentiles,
and missed deadlines (an iteration that starts more than half a period late). Times are s
on one monotonic clock, passed in; the whole run's percentiles in constant memory
(`agent.percentiles`).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from visswarm_fly.agent.percentiles import StreamingPercentiles


class LoopTiming:
    """Start times of loop iterations (s, one monotonic clock) -> period statistics."""

    def __init__(self, period: float, window: int = 300) -> None:
        self.period = period
        self.periods: deque[float] = deque(maxlen=window)
        self.all_periods = StreamingPercentiles()  # for the run's summary
        self.all_jitter = StreamingPercentiles()  # |period - nominal|
        self.iterations = 0
        self.missed = 0
        self._last: float | None = None

    def record(self, start: float, scheduled: float | None = None) -> None:
        """An iteration started at `start`; it was due at `scheduled` (if on a schedule)."""
        if self._last is not None:
            self.periods.append(start - self._last)
            self.all_periods.add(start - self._last)
            self.all_jitter.add(abs(start - self._last - self.period))
        self._last = start
        self.iterations += 1
        if scheduled is not None and start - scheduled > 0.5 * self.period:
            self.missed += 1

    @property
    def mean(self) -> float | None:
        return float(np.mean(self.periods)) if self.periods else None

    @property
    def jitter(self) -> float | None:
        """Standard deviation of the period, s."""
        return float(np.std(self.periods)) if len(self.periods) > 1 else None

    def percentile(self, q: float) -> float | None:
        return float(np.percentile(self.periods, q)) if self.periods else None

    @property
    def missed_fraction(self) -> float:
        return self.missed / self.iterations if self.iterations else 0.0

    def summary(self) -> dict[str, float | int | None]:
        """The whole run: period percentiles and |period - nominal| (jitter) percentiles, s."""
        if self.all_periods.count == 0:
            return {"iterations": self.iterations, "missed": self.missed}
        return {
            "iterations": self.iterations,
            "missed": self.missed,
            "period_p50": self.all_periods.percentile(50),
            "period_p99": self.all_periods.percentile(99),
            "jitter_p50": self.all_jitter.percentile(50),
            "jitter_p99": self.all_jitter.percentile(99),
        }
