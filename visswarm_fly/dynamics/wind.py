"""Wind: a steady disturbance acceleration plus gusts, an Ornstein-Uhlenbeck process per axis.

The vehicle model has no aerodynamics, so wind is the acceleration it causes (m/s²), in
the frame of whoever configures it (local ENU in a mission file, NED in a fleet file).
The gust draws come from a numpy Generator seeded by `WindConfig.seed`: the same seed,
the same gusts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class WindConfig:
    """Wind as a disturbance acceleration, m/s².

    steady: constant part; gust_std: standard deviation of the gust part per axis
    (stationary); gust_tau: gust correlation time, s; seed: seeds the gust draws.
    """

    steady: Vec3 = (0.0, 0.0, 0.0)
    gust_std: float = 0.0
    gust_tau: float = 2.0
    seed: int = 0

    @property
    def gusty(self) -> bool:
        return self.gust_std > 0.0 and self.gust_tau > 0.0


class GustNoise:
    """Standard normal draws for the gusts of `count` vehicles that share one seed.

    `draw(substeps)` is (count, substeps, 3): vehicle, substep, axis.
    """

    def __init__(self, seed: int, count: int) -> None:
        self.count = count
        self._rng = np.random.default_rng(seed)

    def draw(self, substeps: int) -> npt.NDArray[np.float64]:
        return self._rng.standard_normal((self.count, substeps, 3))
