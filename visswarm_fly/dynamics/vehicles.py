"""N vehicles of the one vehicle model: their state, their settings, and `advance`.

Frame: any with z up and the ground at z = `ground` (the simulator's local ENU; the SITL
stub passes its NED with z negated). Metres, seconds, m/s, m/s².
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from visswarm_fly.dynamics.kernel import (
    LIMIT_COLUMNS,
    BoolArray,
    FloatArray,
    IntArray,
    advance,
)
from visswarm_fly.dynamics.wind import GustNoise, WindConfig

INF = math.inf
T = TypeVar("T")


@dataclass(frozen=True)
class Limits:
    """Kinematic limits of one vehicle (m/s, m/s², all >= 0; inf: no limit).

    The simulator limits the 3-D norms (`speed`, `accel`); the SITL stub, like PX4, the
    horizontal norm and the vertical components. Both kinds apply when given.
    """

    speed: float = INF
    accel: float = INF
    horizontal_speed: float = INF
    climb_speed: float = INF
    descent_speed: float = INF
    horizontal_accel: float = INF
    up_accel: float = INF
    down_accel: float = INF

    def row(self) -> tuple[float, ...]:
        """The values in the kernel's LIMIT_* column order."""
        return (
            self.speed,
            self.accel,
            self.horizontal_speed,
            self.climb_speed,
            self.descent_speed,
            self.horizontal_accel,
            self.up_accel,
            self.down_accel,
        )


@dataclass(frozen=True)
class ModelConfig:
    """How one vehicle flies besides its limits.

    lag: time constant of the first-order thrust lag, s (0: none); wind: None for calm;
    ground_friction: a vehicle on the ground whose command does not lift it stops
    (else it may slide along the ground).
    """

    lag: float = 0.0
    wind: WindConfig | None = None
    ground_friction: bool = False


class Vehicles:
    """Positions, velocities, thrust accelerations and gusts of N vehicles.

    `p`, `v`, `a` (N, 3): position, velocity, thrust acceleration after the lag. `gust`
    (N, 3): the gust part of the wind. `on_ground` (N,), `impact_speed` (N,): m/s down at
    the last touchdown. `walls_lo`/`walls_hi` (N, 3): hard planes each vehicle is held
    inside (±inf: none); `wall_events` (N,) counts arrivals at a wall plane.
    """

    def __init__(
        self,
        positions: FloatArray,
        limits: Limits | Sequence[Limits],
        configs: ModelConfig | Sequence[ModelConfig] = ModelConfig(),
        walls_lo: FloatArray | None = None,
        walls_hi: FloatArray | None = None,
        ground: float = 0.0,
    ) -> None:
        n = int(np.asarray(positions).size // 3)
        self.p: FloatArray = np.array(positions, dtype=np.float64).reshape(n, 3)
        self.v: FloatArray = np.zeros((n, 3))
        self.a: FloatArray = np.zeros((n, 3))
        self.gust: FloatArray = np.zeros((n, 3))
        self.ground = float(ground)
        self.on_ground: BoolArray = self.p[:, 2] <= self.ground
        self.impact_speed: FloatArray = np.zeros(n)
        self.contact: BoolArray = np.zeros(n, dtype=bool)
        self.wall_events: IntArray = np.zeros(n, dtype=np.int64)
        self.lo: FloatArray = (
            np.full((n, 3), -np.inf) if walls_lo is None else np.array(walls_lo, dtype=np.float64)
        )
        self.hi: FloatArray = (
            np.full((n, 3), np.inf) if walls_hi is None else np.array(walls_hi, dtype=np.float64)
        )
        self.limits: FloatArray = np.zeros((n, LIMIT_COLUMNS))
        for i, one in enumerate(_per_vehicle(limits, n)):
            self.set_limits(i, one)
        self.lag_tau: FloatArray = np.zeros(n)
        self.friction: BoolArray = np.zeros(n, dtype=bool)
        self.windy: BoolArray = np.zeros(n, dtype=bool)
        self.wind_steady: FloatArray = np.zeros((n, 3))
        self.gust_std: FloatArray = np.zeros(n)
        self.gust_tau: FloatArray = np.ones(n)
        self.winds: list[WindConfig | None] = [None] * n
        for i, config in enumerate(_per_vehicle(configs, n)):
            if config.lag < 0.0:
                raise ValueError("lag must be >= 0")
            self.lag_tau[i] = config.lag
            self.friction[i] = config.ground_friction
            self._put_wind(i, config.wind)
        self._active: BoolArray = np.ones(n, dtype=bool)
        self._thrust: BoolArray = np.ones(n, dtype=bool)
        self._sources: list[tuple[IntArray, GustNoise]] = []
        self._noise: FloatArray = np.zeros((n, 0, 3))
        self._make_sources()
        # Load (or compile) the kernel now, not in the first step: that takes up to a second,
        # and a SITL vehicle's first tick must not stall its fleet's scheduler. Zero substeps
        # change nothing.
        self.advance(self.a, 0, 0.0)

    @classmethod
    def joined(cls, parts: Sequence[Vehicles]) -> Vehicles:
        """The vehicles of `parts` in one `Vehicles`, row after row, each with its own state
        and settings: an `advance` of the whole moves each exactly as one of its part's
        would. Not for gusts (each part draws its own from its seeds): ValueError."""
        if any(part._sources for part in parts):
            raise ValueError("gusts are drawn per Vehicles: parts with gusts cannot be joined")
        grounds = {part.ground for part in parts}
        if len(grounds) != 1:
            raise ValueError("the parts must share one ground")
        configs = [
            ModelConfig(lag=float(lag), wind=wind, ground_friction=bool(friction))
            for part in parts
            for lag, wind, friction in zip(part.lag_tau, part.winds, part.friction, strict=True)
        ]
        whole = cls(
            np.concatenate([part.p for part in parts]),
            Limits(),
            configs,
            walls_lo=np.concatenate([part.lo for part in parts]),
            walls_hi=np.concatenate([part.hi for part in parts]),
            ground=grounds.pop(),
        )
        state = ("v", "a", "gust", "on_ground", "impact_speed", "contact", "wall_events", "limits")
        for name in state:
            getattr(whole, name)[:] = np.concatenate([getattr(part, name) for part in parts])
        return whole

    @property
    def n(self) -> int:
        return int(self.p.shape[0])

    def set_limits(self, i: int, limits: Limits) -> None:
        self.limits[i] = limits.row()

    def set_wind(self, i: int, wind: WindConfig | None) -> None:
        """New wind for vehicle `i`; its gusts restart from zero and from the seed."""
        self._put_wind(i, wind)
        self.gust[i] = 0.0
        self._make_sources()

    def _put_wind(self, i: int, wind: WindConfig | None) -> None:
        self.winds[i] = wind
        self.windy[i] = wind is not None
        w = wind or WindConfig()
        self.wind_steady[i] = w.steady
        self.gust_std[i] = w.gust_std
        self.gust_tau[i] = w.gust_tau

    def _make_sources(self) -> None:
        """One gust draw per distinct seed, over the vehicles that share it."""
        seeds: dict[int, list[int]] = {}
        for i, wind in enumerate(self.winds):
            if wind is not None and wind.gusty:
                seeds.setdefault(wind.seed, []).append(i)
        self._sources = [
            (np.array(rows, dtype=np.int64), GustNoise(seed, len(rows)))
            for seed, rows in seeds.items()
        ]

    def _gust_noise(self, substeps: int) -> FloatArray:
        if self._noise.shape[1] != substeps:
            self._noise = np.zeros((self.n, substeps, 3))
        for rows, source in self._sources:
            self._noise[rows] = source.draw(substeps)
        return self._noise

    def advance(
        self,
        command: FloatArray,
        substeps: int,
        dt: float,
        active: BoolArray | None = None,
        thrust: BoolArray | None = None,
    ) -> None:
        """`substeps` steps of `dt` s under `command` (N, 3) m/s², held throughout.

        `active` (default all): only these vehicles move (the others are left exactly as
        they are); `thrust` (default all): False means no thrust, gravity only.
        """
        advance(
            self.p,
            self.v,
            self.a,
            self.gust,
            self.on_ground,
            self.contact,
            self.wall_events,
            self.impact_speed,
            np.ascontiguousarray(command, dtype=np.float64),
            self._active if active is None else np.ascontiguousarray(active, dtype=np.bool_),
            self._thrust if thrust is None else np.ascontiguousarray(thrust, dtype=np.bool_),
            self.limits,
            self.lag_tau,
            self.wind_steady,
            self.gust_std,
            self.gust_tau,
            self.windy,
            self.friction,
            self.lo,
            self.hi,
            self._gust_noise(int(substeps)),
            int(substeps),
            float(dt),
            self.ground,
        )


def _per_vehicle(value: T | Sequence[T], n: int) -> list[T]:
    if isinstance(value, Sequence):
        if len(value) != n:
            raise ValueError(f"expected {n} values, got {len(value)}")
        return list(value)
    return [value] * n
