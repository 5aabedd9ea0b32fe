"""One agent's control step and the timing of its 30 Hz loop.

`SwarmStep` is the onboard use of `core.SwarmController` with N = 1 — the same code and
configuration as the simulator (visual controller, drag, target PID, altitude band, walls,
turning limiter, speed), so nothing about the model is re-implemented here. Input: own
position and velocity (ENU about the mission origin, m, m/s), heading ψ (rad), and the
neighbours' positions (ENU, m) from the FADAR table; output: a world acceleration (ENU
m/s², already norm-clamped by the core to `flight.max_accel`) and the heading rate to fly.

`LoopTiming` measures the loop: period mean and jitter (standard deviation), percentiles,
and missed deadlines (an iteration that starts more than half a period late).
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.mission.schema import Mission

FloatArray = NDArray[np.float64]


class SwarmStep:
    """The swarm controller of one agent (`agent_id`), with the mission's settings for it."""

    def __init__(self, mission: Mission, agent_id: int, seed: int | None = None) -> None:
        self.mission = mission
        self.agent_id = agent_id
        self.rng = np.random.default_rng(seed if seed is not None else agent_id)
        self.controller = SwarmController(
            mission.controller_for(agent_id),
            mission.observation_for(agent_id),
            1,
            mission.flight.max_accel,
            self.rng,
        )
        self.controller.set_active(None, False)
        self.target: tuple[float, float, float] | None = None
        self.direction: tuple[float, float, float] | None = None

    @property
    def heading_rate(self) -> float:
        """rad/s, CCW (ENU): the mission's sweep of the free heading."""
        return float(self.controller.heading_rates[0])

    def start(self, position: ArrayLike) -> None:
        """Swarm on: fresh PIDs, and the target set to where the agent is now."""
        p = tuple(float(x) for x in np.asarray(position, dtype=float).reshape(3))
        self.controller.set_active(None, False)
        self.controller.set_active(None, True)
        self.set_target((p[0], p[1], p[2]))

    def stop(self) -> None:
        self.controller.set_active(None, False)

    def set_target(self, position: tuple[float, float, float]) -> None:
        self.controller.set_target(None, position)
        self.target, self.direction = position, None

    def set_direction(self, direction: tuple[float, float, float]) -> None:
        self.controller.set_direction(None, direction)
        self.target, self.direction = None, direction

    def release(self) -> None:
        self.controller.release(None)
        self.target = self.direction = None

    def set_speed(self, on: bool, target: float | None) -> None:
        self.controller.set_speed(None, on, target)

    def step(
        self,
        position: ArrayLike,
        velocity: ArrayLike,
        heading: float,
        neighbours: ArrayLike,
        dt: float,
    ) -> FloatArray:
        """World acceleration (3,) m/s² for this agent; neighbours (K, 3) ENU m."""
        others = np.asarray(neighbours, dtype=float).reshape(-1, 3)
        starts = np.array([0, len(others)], dtype=np.int64)
        accel = self.controller.step(
            np.asarray(position, dtype=float).reshape(1, 3),
            np.asarray(velocity, dtype=float).reshape(1, 3),
            np.array([heading]),
            others,
            starts,
            dt,
        )
        return np.asarray(accel[0], dtype=float)


class LoopTiming:
    """Start times of loop iterations (s, one monotonic clock) -> period statistics."""

    def __init__(self, period: float, window: int = 300) -> None:
        self.period = period
        self.periods: deque[float] = deque(maxlen=window)
        self.all_periods: deque[float] = deque(maxlen=200_000)  # for the run's summary
        self.iterations = 0
        self.missed = 0
        self._last: float | None = None

    def record(self, start: float, scheduled: float | None = None) -> None:
        """An iteration started at `start`; it was due at `scheduled` (if on a schedule)."""
        if self._last is not None:
            self.periods.append(start - self._last)
            self.all_periods.append(start - self._last)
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
        periods = np.asarray(self.all_periods, dtype=float)
        if periods.size == 0:
            return {"iterations": self.iterations, "missed": self.missed}
        jitter = np.abs(periods - self.period)
        return {
            "iterations": self.iterations,
            "missed": self.missed,
            "period_p50": float(np.percentile(periods, 50)),
            "period_p99": float(np.percentile(periods, 99)),
            "jitter_p50": float(np.percentile(jitter, 50)),
            "jitter_p99": float(np.percentile(jitter, 99)),
        }
