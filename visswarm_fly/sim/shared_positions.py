"""The simulator's model of the shared positions: what a FADAR agent would have received.

Off by default (`observation.fadar` ideal: every agent draws the others' true positions at
once, the paper's scenarios). With a rate other than 10 Hz or any delay, jitter or loss:

1. every agent publishes its position and velocity at `rate` Hz, each with its own phase
   (seeded), sampled at the control tick at or after its publication time;
2. each publication reaches the others `delay` s later, plus a uniform ±`jitter` s (never
   before it was sent; later ones may overtake earlier ones), or never, with probability
   `loss`; one draw per publication, the same for every receiver (a broadcast);
3. every agent draws each neighbour from the newest publication that has arrived (an
   older one arriving late is ignored, as the neighbour table drops it as out of order),
   through the agent's own `fadar.compensation.compensate` at the tick's time (`compensate`,
   `horizon`, `extrapolate`: with the acceleration estimated, as the agent's neighbour
   table does, from the velocities of the last two publications that arrived, clamped to
   `flight.max_accel`); a neighbour nothing has arrived from for `flight.peer_timeout` s is drawn
   where its newest publication put it, not moved, until `flight.silent_peer_hold` s after
   that publication arrived, then not at all, as the table keeps a peer fallen silent.

The draws come from a generator of their own (seeded from sim.seed), so the network's
settings never change the start jitter or the controllers' noise. Publications waiting to
arrive sit in a ring buffer per agent, deep enough for the longest delay (memory: 48 bytes
× agents × (rate × (delay + jitter) + 2)).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from visswarm_fly.fadar.compensation import acceleration, compensate
from visswarm_fly.mission.schema import FadarConfig

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

STREAM = 0x5EED_FADA  # the network's own random stream next to sim.seed


class SharedPositions:
    """The received positions of `n` agents, advanced once per control tick (`tick`)."""

    def __init__(
        self,
        config: FadarConfig,
        positions: FloatArray,
        velocities: FloatArray,
        control_hz: float,
        peer_timeout: float,
        seed: int,
        silent_hold: float = 0.0,
        acceleration_limit: float = 3.0,
    ) -> None:
        n = len(positions)
        self.acceleration_limit = acceleration_limit  # m/s²
        self.config = config
        self.dt = 1.0 / control_hz
        self.period = 1.0 / config.rate
        self.peer_timeout = peer_timeout
        self.silent_hold = silent_hold
        self.rng = np.random.default_rng([seed, STREAM])
        self.ticks = 0
        self.next_publication = self.rng.uniform(0.0, self.period, n)
        # Publications per agent kept until they arrive: the longest delay's worth, and two.
        self.depth = math.ceil((config.delay + config.jitter) * config.rate) + 2
        self._sent = np.full((self.depth, n), -np.inf)
        self._arrives = np.full((self.depth, n), np.inf)
        self._p = np.zeros((self.depth, n, 3))
        self._v = np.zeros((self.depth, n, 3))
        self._slot = np.zeros(n, dtype=np.int64)
        self._columns = np.arange(n)
        # What has arrived: everyone heard everyone's start at t = 0.
        self.stamp = np.zeros(n)
        self.received = np.zeros(n)
        self.p = np.array(positions, dtype=np.float64)
        self.v = np.array(velocities, dtype=np.float64)
        self.a = np.zeros_like(self.v)  # estimated from the last two that arrived, m/s²
        self.positions = self.p.copy()  # what is drawn this tick (compensated)
        self.kept = np.ones(n, dtype=bool)

    @property
    def time(self) -> float:
        return self.ticks * self.dt

    def tick(self, positions: FloatArray, velocities: FloatArray) -> None:
        """The true state at this tick's time: publish what is due, receive what arrived,
        and compute `positions`/`kept` (what every agent draws of each other one now)."""
        t = self.time
        self._publish(t, positions, velocities)
        self._receive(t)
        c = self.config
        drawn = compensate(self.p, self.v, self.stamp, t, c.horizon, c.compensate,
                           self.a if c.second_order else None)
        quiet = t - self.received
        silent = (quiet > self.peer_timeout) & (quiet <= self.silent_hold)
        self.positions = np.where(silent[:, None], self.p, drawn.positions)
        self.kept = (drawn.kept & (quiet <= self.peer_timeout)) | silent
        self.ticks += 1

    def _publish(self, t: float, positions: FloatArray, velocities: FloatArray) -> None:
        due = np.flatnonzero(self.next_publication <= t + 1e-9)
        if len(due) == 0:
            return
        arrives = self._arrivals(t, due)
        rows = self._slot[due]
        self._sent[rows, due] = t
        self._arrives[rows, due] = arrives
        self._p[rows, due] = positions[due]
        self._v[rows, due] = velocities[due]
        self._slot[due] = (rows + 1) % self.depth
        # The next publication time after t (more than one period behind: skipped, as an
        # agent publishing at more than the tick rate is sampled once a tick).
        late = t - self.next_publication[due]
        self.next_publication[due] += self.period * (np.floor(late / self.period + 1e-9) + 1.0)

    def _arrivals(self, t: float, due: IntArray) -> FloatArray:
        """When the publications of agents `due` at `t` s arrive (s; inf: lost): the
        network's model (a benchmark may replace it, see bench/bench_hold_delay.py)."""
        c = self.config
        delay = np.full(len(due), c.delay)
        if c.jitter > 0.0:
            delay += self.rng.uniform(-c.jitter, c.jitter, len(due))
        arrives = t + np.maximum(delay, 0.0)
        if c.loss > 0.0:
            arrives[self.rng.random(len(due)) < c.loss] = np.inf
        return arrives

    def _receive(self, t: float) -> None:
        arrived = (self._arrives <= t + 1e-9) & (self._sent > self.stamp)
        if not arrived.any():
            return
        sent = np.where(arrived, self._sent, -np.inf)
        best = np.argmax(sent, axis=0)
        newest = sent[best, self._columns]
        take = np.flatnonzero(newest > -np.inf)
        rows = best[take]
        if self.config.second_order:  # only estimated when it is used
            self.a[take] = acceleration(self.v[take], self.stamp[take], self._v[rows, take],
                                        newest[take], self.acceleration_limit)
        self.stamp[take] = newest[take]
        self.received[take] = t
        self.p[take] = self._p[rows, take]
        self.v[take] = self._v[rows, take]

    def keep(self, neighbours: IntArray, starts: IntArray) -> tuple[IntArray, IntArray]:
        """Neighbour lists (flat agent indices, segment starts) without the agents nothing
        usable has arrived from."""
        keep = self.kept[neighbours]
        if keep.all():
            return neighbours, starts
        counts = np.concatenate(([0], np.cumsum(keep, dtype=np.int64)))
        return neighbours[keep], counts[starts].astype(np.int64)
