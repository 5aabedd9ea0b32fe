"""Setpoints at the MAVLink edge: ENU commands -> clamped NED setpoints, and the type masks.

Pure functions (no MAVSDK): the agent's commands are in local ENU about the mission origin
with heading ψ counter-clockwise from east; MAVLink wants NED and yaw clockwise from north
(`visswarm_fly.core.frames`). Every value is clamped to the flight limits here, just before
it leaves the process.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.core.frames import enu_to_ned
from visswarm_fly.decisions.safety import clamp_acceleration, clamp_yaw_rate

Vec3 = tuple[float, float, float]

# SET_POSITION_TARGET_LOCAL_NED type mask bits (POSITION_TARGET_TYPEMASK): a set bit ignores.
_IGNORE_POS = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
_IGNORE_VEL = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
)
_IGNORE_ACC = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
_IGNORE_YAW = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
MASK_ACCEL_YAW_RATE = _IGNORE_POS | _IGNORE_VEL | _IGNORE_YAW  # 1087
MASK_POSITION_YAW_RATE = _IGNORE_VEL | _IGNORE_ACC | _IGNORE_YAW  # 1528
MASK_VELOCITY_YAW_RATE = _IGNORE_POS | _IGNORE_ACC | _IGNORE_YAW  # 1479
MAV_FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
MAV_CMD_DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # DO_SET_MODE p1
PX4_MAIN_MODE_OFFBOARD = mavutil.PX4_CUSTOM_MAIN_MODE_OFFBOARD
MAX_YAW_RATE = 1.0  # rad/s: no mission needs a faster sweep; a cap against a bad config


@dataclass(frozen=True)
class Limits:
    """What any setpoint may ask: m/s², m/s, rad/s."""

    max_accel: float
    max_speed: float
    max_yaw_rate: float = MAX_YAW_RATE


def acceleration_setpoint(
    accel_enu: ArrayLike, velocity_enu: ArrayLike, heading_rate: float, limits: Limits
) -> tuple[Vec3, float]:
    """ENU acceleration (m/s²) and heading rate (rad/s CCW) -> clamped NED acceleration and
    NED yaw rate (rad/s, clockwise: the sign flips)."""
    a = clamp_acceleration(accel_enu, velocity_enu, limits.max_accel, limits.max_speed)
    n, e, d = enu_to_ned(a).tolist()
    return (n, e, d), -clamp_yaw_rate(heading_rate, limits.max_yaw_rate)


def position_setpoint(target_enu: ArrayLike, own_enu: ArrayLike, own_local_ned: ArrayLike) -> Vec3:
    """A target in mission ENU (m) as a position in the autopilot's local NED frame.

    The autopilot's local frame is about its own home, not the mission origin, so the
    target is placed relative to where the vehicle is in both frames.
    """
    offset = np.asarray(target_enu, dtype=float) - np.asarray(own_enu, dtype=float)
    n, e, d = (float(x) for x in np.asarray(own_local_ned, dtype=float) + enu_to_ned(offset))
    return n, e, d
