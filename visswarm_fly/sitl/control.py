"""What each flight mode commands: NED acceleration and yaw rate from the vehicle state.

A PX4-like cascade (position P -> velocity P -> acceleration), gains and speed limits
from the parameter table. Frames: local NED of the vehicle, m, m/s, m/s^2, rad.
Setpoints hold NaN for "not given" per axis (PX4 does the same inside its trajectory
setpoint); the receiving code has already rejected non-finite values in used fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.sitl.physics import Airframe, Vec3, wrap_pi

NAN = float("nan")
YAW_P = 2.8  # 1/s, yaw error -> yaw rate (PX4 MC_YAW_P)


@dataclass(frozen=True)
class Setpoint:
    """A local-NED setpoint; NaN components are not given (the axis is left free)."""

    position: Vec3 = (NAN, NAN, NAN)
    velocity: Vec3 = (NAN, NAN, NAN)
    acceleration: Vec3 = (NAN, NAN, NAN)
    yaw: float = NAN  # rad, clockwise from north
    yaw_rate: float = NAN  # rad/s


def hold_at(position: Vec3, yaw: float) -> Setpoint:
    """Hold a position and a yaw (LOITER, POSCTL without sticks)."""
    return Setpoint(position=position, yaw=yaw)


def _clip(value: float, low: float, high: float) -> float:
    value = low if low > value else value  # min(max(value, low), high), without the calls
    return high if high < value else value


def track(setpoint: Setpoint, body: Airframe, params: ParameterTable,
          xy_speed: float | None = None, climb_speed: float | None = None,
          descent_speed: float | None = None) -> tuple[Vec3, float]:
    """Acceleration (m/s^2 NED) and yaw rate (rad/s) that fly `setpoint`.

    Per axis: position given -> v = P * error (+ velocity feed-forward); else velocity
    given -> that velocity; then a = P_v * (v - v_now) + acceleration feed-forward. An
    axis with only an acceleration flies that acceleration; an axis with nothing holds
    zero velocity. Speeds are limited to MPC_XY_VEL_MAX / MPC_Z_VEL_MAX_* (or the lower
    speeds given, for auto modes).
    """
    if _acceleration_only(setpoint):  # offboard acceleration (a swarm's): flown as given
        a = setpoint.acceleration
        return (a[0], a[1], a[2]), yaw_command(setpoint, body, params)
    xy_max = params["MPC_XY_VEL_MAX"] if xy_speed is None else xy_speed
    up_max = params["MPC_Z_VEL_MAX_UP"] if climb_speed is None else climb_speed
    dn_max = params["MPC_Z_VEL_MAX_DN"] if descent_speed is None else descent_speed
    gains_p = (params["MPC_XY_P"], params["MPC_XY_P"], params["MPC_Z_P"])
    gains_v = (params["MPC_XY_VEL_P_ACC"], params["MPC_XY_VEL_P_ACC"], params["MPC_Z_VEL_P_ACC"])
    position, velocity = body.position, body.velocity  # one read each (they are copies)
    desired: list[float] = [NAN, NAN, NAN]
    for k in range(3):
        p_sp, v_sp, a_sp = setpoint.position[k], setpoint.velocity[k], setpoint.acceleration[k]
        if not math.isnan(p_sp):
            desired[k] = gains_p[k] * (p_sp - position[k]) + (
                0.0 if math.isnan(v_sp) else v_sp
            )
        elif not math.isnan(v_sp):
            desired[k] = v_sp
        elif math.isnan(a_sp):
            desired[k] = 0.0
    if not math.isnan(desired[0]) and not math.isnan(desired[1]):
        speed = math.hypot(desired[0], desired[1])
        if speed > xy_max:
            desired[0] *= xy_max / speed
            desired[1] *= xy_max / speed
    if not math.isnan(desired[2]):
        desired[2] = _clip(desired[2], -up_max, dn_max)
    accel: list[float] = [0.0, 0.0, 0.0]
    for k in range(3):
        a_ff = setpoint.acceleration[k]
        a_ff = 0.0 if math.isnan(a_ff) else a_ff
        if math.isnan(desired[k]):
            accel[k] = a_ff
        else:
            if k < 2 and math.isnan(desired[1 - k]):
                desired[k] = _clip(desired[k], -xy_max, xy_max)
            accel[k] = gains_v[k] * (desired[k] - velocity[k]) + a_ff
    return (accel[0], accel[1], accel[2]), yaw_command(setpoint, body, params)


def _acceleration_only(setpoint: Setpoint) -> bool:
    """Every acceleration axis given and no position or velocity: `track` then commands
    exactly the given acceleration (each axis: no desired velocity, its feed-forward only)."""
    p, v, a = setpoint.position, setpoint.velocity, setpoint.acceleration
    isnan = math.isnan
    if not (isnan(p[0]) and isnan(p[1]) and isnan(p[2])):
        return False
    if not (isnan(v[0]) and isnan(v[1]) and isnan(v[2])):
        return False
    return not (isnan(a[0]) or isnan(a[1]) or isnan(a[2]))


def yaw_command(setpoint: Setpoint, body: Airframe, params: ParameterTable) -> float:
    """Yaw rate (rad/s): the given rate, or towards the given yaw, or zero."""
    if not math.isnan(setpoint.yaw_rate):
        limit = math.radians(params["MC_YAWRATE_MAX"])
        return _clip(setpoint.yaw_rate, -limit, limit)
    if not math.isnan(setpoint.yaw):
        limit = math.radians(params["MPC_YAWRAUTO_MAX"])
        return _clip(YAW_P * wrap_pi(setpoint.yaw - body.yaw), -limit, limit)
    return 0.0


def descent_speed(body: Airframe, params: ParameterTable) -> float:
    """Landing descent speed, m/s: fast high up, MPC_LAND_SPEED below MPC_LAND_ALT1."""
    if -body.position[2] > params["MPC_LAND_ALT1"]:
        return params["MPC_Z_VEL_MAX_DN"]
    return params["MPC_LAND_SPEED"]
