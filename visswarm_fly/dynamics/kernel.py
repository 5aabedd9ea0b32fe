"""The compiled step of the vehicle model (see `visswarm_fly.dynamics` for the equations).

One numba loop over vehicles and substeps. Arrays are (N,) or (N, 3) float64 unless said;
the frame is any with z up (the simulator's ENU; the SITL stub negates its NED z).
Column order of `limits` (N, 8): the `LIMIT_*` indices below.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from visswarm_fly.jit.compiler import njit

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

GRAVITY = 9.80665  # m/s²

# Columns of the (N, 8) limits array, m/s and m/s² (inf: no limit).
LIMIT_SPEED = 0  # |v|, 3-D norm
LIMIT_ACCEL = 1  # |a_cmd|, 3-D norm
LIMIT_HORIZONTAL_SPEED = 2  # |(v_x, v_y)|
LIMIT_CLIMB_SPEED = 3  # v_z <= this
LIMIT_DESCENT_SPEED = 4  # v_z >= -this
LIMIT_HORIZONTAL_ACCEL = 5  # |(a_x, a_y)| of the command
LIMIT_UP_ACCEL = 6  # a_z <= this
LIMIT_DOWN_ACCEL = 7  # a_z >= -this
LIMIT_COLUMNS = 8


@njit(cache=True)
def advance(
    p: FloatArray,
    v: FloatArray,
    a: FloatArray,
    gust: FloatArray,
    on_ground: BoolArray,
    contact: BoolArray,
    wall_events: IntArray,
    impact_speed: FloatArray,
    command: FloatArray,
    active: BoolArray,
    thrust: BoolArray,
    limits: FloatArray,
    lag_tau: FloatArray,
    wind_steady: FloatArray,
    gust_std: FloatArray,
    gust_tau: FloatArray,
    windy: BoolArray,
    friction: BoolArray,
    lo: FloatArray,
    hi: FloatArray,
    noise: FloatArray,
    substeps: int,
    dt: float,
    ground: float,
) -> None:
    """`substeps` semi-implicit Euler steps of `dt` s with `command` (m/s²) held.

    State (updated in place): p, v, a (the thrust acceleration after the lag), gust,
    on_ground, contact (touching a wall plane), wall_events, impact_speed. Inactive
    vehicles are left exactly as they are. `thrust` False: no thrust, gravity only, no
    speed limit. `noise` (N, substeps, 3) are standard normal draws for the gusts, read
    only where `windy` and gust_std > 0.
    """
    n = p.shape[0]
    for i in range(n):
        if not active[i]:
            continue
        # The command, clipped once: it is held for every substep.
        ax, ay, az = command[i, 0], command[i, 1], command[i, 2]
        lifting = False
        if thrust[i]:
            a_norm = np.sqrt(ax * ax + ay * ay + az * az)
            if a_norm > limits[i, LIMIT_ACCEL]:
                s = limits[i, LIMIT_ACCEL] / a_norm
                ax *= s
                ay *= s
                az *= s
            horizontal = math.hypot(ax, ay)
            if horizontal > limits[i, LIMIT_HORIZONTAL_ACCEL]:
                s = limits[i, LIMIT_HORIZONTAL_ACCEL] / horizontal
                ax *= s
                ay *= s
            az = min(max(az, -limits[i, LIMIT_DOWN_ACCEL]), limits[i, LIMIT_UP_ACCEL])
            lifting = az > 0.0
        tau = lag_tau[i]
        blend = 1.0 if tau <= 0.0 else 1.0 - math.exp(-dt / tau)
        gusty = windy[i] and gust_std[i] > 0.0 and gust_tau[i] > 0.0
        decay = 0.0
        spread = 0.0
        if gusty:
            decay = math.exp(-dt / gust_tau[i])
            spread = gust_std[i] * math.sqrt(1.0 - decay * decay)
        for step in range(substeps):
            # First-order lag of the thrust acceleration (none when tau = 0).
            if not thrust[i]:
                a[i, 0] = 0.0
                a[i, 1] = 0.0
                a[i, 2] = 0.0
            elif tau <= 0.0:
                a[i, 0] = ax
                a[i, 1] = ay
                a[i, 2] = az
            else:
                a[i, 0] += (ax - a[i, 0]) * blend
                a[i, 1] += (ay - a[i, 1]) * blend
                a[i, 2] += (az - a[i, 2]) * blend
            ex, ey, ez = a[i, 0], a[i, 1], a[i, 2]
            if windy[i]:
                if gusty:
                    for k in range(3):
                        gust[i, k] = gust[i, k] * decay + spread * noise[i, step, k]
                wx = wind_steady[i, 0] + gust[i, 0]
                wy = wind_steady[i, 1] + gust[i, 1]
                wz = wind_steady[i, 2] + gust[i, 2]
                if not (friction[i] and on_ground[i] and not lifting):
                    # (friction holds a vehicle that sits on the ground)
                    ex += wx
                    ey += wy
                    ez += wz
            if not thrust[i]:
                ez -= GRAVITY
            v[i, 0] += ex * dt
            v[i, 1] += ey * dt
            v[i, 2] += ez * dt
            if thrust[i]:
                speed = np.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
                if speed > limits[i, LIMIT_SPEED]:
                    s = limits[i, LIMIT_SPEED] / speed
                    v[i, 0] *= s
                    v[i, 1] *= s
                    v[i, 2] *= s
                horizontal = math.hypot(v[i, 0], v[i, 1])
                if horizontal > limits[i, LIMIT_HORIZONTAL_SPEED]:
                    s = limits[i, LIMIT_HORIZONTAL_SPEED] / horizontal
                    v[i, 0] *= s
                    v[i, 1] *= s
                v[i, 2] = min(
                    max(v[i, 2], -limits[i, LIMIT_DESCENT_SPEED]), limits[i, LIMIT_CLIMB_SPEED]
                )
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
            if p[i, 2] <= ground:
                # The ground holds; arriving on it is no wall event.
                if not on_ground[i]:
                    impact_speed[i] = max(-v[i, 2], 0.0)
                p[i, 2] = ground
                if v[i, 2] < 0.0:
                    v[i, 2] = 0.0
                if friction[i] and not lifting:
                    v[i, 0] = 0.0
                    v[i, 1] = 0.0
                    v[i, 2] = 0.0
                on_ground[i] = v[i, 2] <= 0.0
            else:
                on_ground[i] = False
            if touching and not contact[i]:
                wall_events[i] += 1
            contact[i] = touching
