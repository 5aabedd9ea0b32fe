"""The simulator's agents as vehicles of the one vehicle model (`visswarm_fly.dynamics`).

Explicit (semi-implicit) Euler at `physics_hz`; the acceleration command is held for the
substeps between two control ticks. The simulator's limits are the 3-D norms
`sim.max_speed` and `sim.max_accel`; by default there is no thrust lag, no wind and no
ground friction (docs/model.md section 6: a point mass), and a mission's `sim:` section can ask for
them (`lag`, `wind`, `ground_friction`: docs/model.md).

Hard planes: the ground (z = 0) and, where a group has `controller.walls`, the faces of
its walls box. The controller's wall *repulsion* (docs/model.md, section 4) pushes agents away from
them; the planes only make sure nothing passes through: an agent reaching a plane is held
on it, the velocity component into the plane is dropped, and each arrival is counted.

Frames: world ENU, metres, seconds. Headings (the simulator's own: the vehicle model has
none) integrate in a second compiled loop.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from visswarm_fly.dynamics import Limits, ModelConfig, Vehicles
from visswarm_fly.dynamics.kernel import BoolArray, FloatArray, IntArray

__all__ = ["GROUND_Z", "BoolArray", "FloatArray", "IntArray", "PointMasses"]

GROUND_Z = 0.0  # m, the ground plane of local ENU
_TWO_PI = 2.0 * np.pi


@numba.njit(cache=True)
def _turn(
    heading: FloatArray, heading_rates: FloatArray, moving: BoolArray, turn_time: float
) -> None:
    # h += rate·(substeps·dt) if moving, then h mod 2π for all (Python's float modulo).
    for i in range(heading.shape[0]):
        if moving[i]:
            heading[i] += heading_rates[i] * turn_time
        heading[i] = heading[i] % _TWO_PI


class PointMasses:
    """Positions, velocities and headings of N agents, and the planes that hold them.

    `max_speed`, `max_accel` (N,) per agent: 3-D norm limits; `walls_lo`/`walls_hi` (N, 3)
    the box each agent is held in (±inf where a group has no walls); the ground z = 0
    always holds. `configs`: lag, wind and ground friction per agent (default: none).
    `wall_events` (N,) counts arrivals at a wall plane (not at the ground).
    """

    def __init__(
        self,
        positions: FloatArray,
        max_speed: FloatArray,
        max_accel: FloatArray,
        walls_lo: FloatArray | None = None,
        walls_hi: FloatArray | None = None,
        configs: ModelConfig | Sequence[ModelConfig] | None = None,
    ) -> None:
        limits = [
            Limits(speed=float(s), accel=float(a))
            for s, a in zip(np.ravel(max_speed), np.ravel(max_accel), strict=True)
        ]
        self.vehicles = Vehicles(
            positions, limits, configs or ModelConfig(), walls_lo, walls_hi, ground=GROUND_Z
        )
        # The model's arrays themselves (updated in place by every advance).
        self.p: FloatArray = self.vehicles.p
        self.v: FloatArray = self.vehicles.v
        self.wall_events: IntArray = self.vehicles.wall_events
        self.heading: FloatArray = np.zeros(self.vehicles.n)

    @property
    def n(self) -> int:
        return self.vehicles.n

    def advance(
        self,
        command: FloatArray,
        moving: BoolArray,
        substeps: int,
        dt: float,
        heading_rates: FloatArray,
    ) -> None:
        """`substeps` Euler steps of `dt` s, `command` (N, 3) m/s² held; only `moving`
        agents move, and only their headings integrate `heading_rates` (rad/s)."""
        moving = np.ascontiguousarray(moving, dtype=np.bool_)
        _turn(
            self.heading,
            np.ascontiguousarray(heading_rates, dtype=np.float64),
            moving,
            substeps * dt,
        )
        self.vehicles.advance(command, substeps, dt, active=moving)
