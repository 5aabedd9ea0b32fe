"""Point-mass physics of the simulator: a 3-D double integrator per agent (spec section 6).

Explicit Euler at `physics_hz`; the acceleration command is held for the substeps between
two control ticks. Per substep and agent: the command is clipped to `max_accel` (norm),
`v += a dt`, the speed clipped to `max_speed` (norm), `p += v dt`. No jerk limit.

Hard planes: the ground (z = 0) and, where a group has `controller.walls`, the faces of
its walls box. The controller's wall *repulsion* (spec section 4) pushes agents away from
them; the planes only make sure nothing passes through: an agent reaching a plane is held
on it, the velocity component into the plane is dropped, and each arrival is counted.

Frames: world ENU, metres, seconds. The integrator is one numba loop over agents and
substeps (a control tick costs microseconds even for a thousand agents), headings included.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

GROUND_Z = 0.0  # m, the ground plane of local ENU
_TWO_PI = 2.0 * np.pi


@numba.njit(cache=True)
def _integrate(
    p: FloatArray,
    v: FloatArray,
    command: FloatArray,
    moving: BoolArray,
    max_speed: FloatArray,
    max_accel: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    substeps: int,
    dt: float,
    ground: float,
    contact: BoolArray,
    wall_events: IntArray,
    heading: FloatArray,
    heading_rates: FloatArray,
    turn_time: float,
) -> None:
    n = p.shape[0]
    for i in range(n):
        # Headings as numpy did them (h += rate·(substeps·dt) if moving, then h mod 2π
        # for all, Python's float modulo): the same bits, so runs do not change.
        if moving[i]:
            heading[i] += heading_rates[i] * turn_time
        heading[i] = heading[i] % _TWO_PI
        if not moving[i]:
            continue
        ax, ay, az = command[i, 0], command[i, 1], command[i, 2]
        a_norm = np.sqrt(ax * ax + ay * ay + az * az)
        if a_norm > max_accel[i]:
            s = max_accel[i] / a_norm
            ax *= s
            ay *= s
            az *= s
        for _ in range(substeps):
            v[i, 0] += ax * dt
            v[i, 1] += ay * dt
            v[i, 2] += az * dt
            speed = np.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
            if speed > max_speed[i]:
                s = max_speed[i] / speed
                v[i, 0] *= s
                v[i, 1] *= s
                v[i, 2] *= s
            touching = False
            for k in range(3):
                p[i, k] += v[i, k] * dt
                if p[i, k] < lo[i, k]:
                    p[i, k] = lo[i, k]
                    if v[i, k] < 0.0:
                        v[i, k] = 0.0
                    touching = True
                elif p[i, k] > hi[i, k]:
                    p[i, k] = hi[i, k]
                    if v[i, k] > 0.0:
                        v[i, k] = 0.0
                    touching = True
            if p[i, 2] < ground:
                # The ground holds too, but landing on it is no wall event.
                p[i, 2] = ground
                if v[i, 2] < 0.0:
                    v[i, 2] = 0.0
            if touching and not contact[i]:
                wall_events[i] += 1
            contact[i] = touching


class PointMasses:
    """Positions, velocities and headings of N agents, and the planes that hold them.

    `max_speed`, `max_accel` (N,) per agent; `walls_lo`/`walls_hi` (N, 3) the box each agent
    is held in (±inf where a group has no walls); the ground z = 0 always holds.
    `wall_events` (N,) counts arrivals at a wall plane (not at the ground).
    """

    def __init__(
        self,
        positions: FloatArray,
        max_speed: FloatArray,
        max_accel: FloatArray,
        walls_lo: FloatArray | None = None,
        walls_hi: FloatArray | None = None,
    ) -> None:
        n = positions.shape[0]
        self.p: FloatArray = np.array(positions, dtype=np.float64).reshape(n, 3)
        self.v: FloatArray = np.zeros((n, 3))
        self.heading: FloatArray = np.zeros(n)
        self.max_speed = np.ascontiguousarray(max_speed, dtype=np.float64)
        self.max_accel = np.ascontiguousarray(max_accel, dtype=np.float64)
        lo = np.full((n, 3), -np.inf) if walls_lo is None else np.array(walls_lo, dtype=np.float64)
        hi = np.full((n, 3), np.inf) if walls_hi is None else np.array(walls_hi, dtype=np.float64)
        self.lo: FloatArray = lo
        self.hi: FloatArray = hi
        self.contact: BoolArray = np.zeros(n, dtype=bool)
        self.wall_events: IntArray = np.zeros(n, dtype=np.int64)

    @property
    def n(self) -> int:
        return int(self.p.shape[0])

    def advance(
        self,
        command: FloatArray,
        moving: BoolArray,
        substeps: int,
        dt: float,
        heading_rates: FloatArray,
    ) -> None:
        """`substeps` Euler steps of `dt` s, `command` (N, 3) m/s² held; only `moving` agents move.

        Headings integrate `heading_rates` (rad/s) for every moving agent (in the same
        compiled call).
        """
        _integrate(
            self.p,
            self.v,
            np.ascontiguousarray(command, dtype=np.float64),
            np.ascontiguousarray(moving, dtype=np.bool_),
            self.max_speed,
            self.max_accel,
            self.lo,
            self.hi,
            int(substeps),
            float(dt),
            GROUND_Z,
            self.contact,
            self.wall_events,
            self.heading,
            np.ascontiguousarray(heading_rates, dtype=np.float64),
            substeps * dt,
        )
