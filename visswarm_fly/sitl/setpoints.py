"""SET_POSITION_TARGET_LOCAL_NED -> a local-NED Setpoint, with PX4's validity rules.

Type mask bits (POSITION_TARGET_TYPEMASK): 1,2,4 ignore x,y,z; 8,16,32 ignore vx,vy,vz;
64,128,256 ignore ax,ay,az; 512 FORCE (accelerations are forces: PX4 rejects that);
1024 ignore yaw; 2048 ignore yaw rate. A setpoint must use at least one position,
velocity or acceleration axis; every used field must be finite.
Frames: LOCAL_NED (absolute), LOCAL_OFFSET_NED (position relative to the vehicle),
BODY_NED and BODY_OFFSET_NED (velocity, acceleration and position offset in the
vehicle's yaw-rotated frame: x forward, y right, z down). Yaw is always absolute NED.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.sitl.control import NAN, Setpoint
from visswarm_fly.sitl.physics import Vec3

IGNORE_POSITION = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE,
)
IGNORE_VELOCITY = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE,
)
IGNORE_ACCEL = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE,
    mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE,
)
FORCE_SET = mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET
IGNORE_YAW = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
IGNORE_YAW_RATE = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE

SUPPORTED_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
)


class SetpointRejected(ValueError):
    """The setpoint is not one PX4 would fly; the message names the reason (a counter key)."""


def _pick(values: Vec3, mask: int, bits: tuple[int, int, int]) -> Vec3:
    picked = tuple(NAN if mask & bit else float(v) for v, bit in zip(values, bits, strict=True))
    return picked[0], picked[1], picked[2]


def _rotate_yaw(values: Vec3, yaw: float) -> Vec3:
    c, s = math.cos(yaw), math.sin(yaw)
    x, y, z = values
    return c * x - s * y, s * x + c * y, z


def decode_setpoint(msg: mavlink.MAVLink_set_position_target_local_ned_message,
                    position_now: Vec3, yaw_now: float) -> Setpoint:
    """The local-NED setpoint a SET_POSITION_TARGET_LOCAL_NED asks for; raises
    SetpointRejected for a FORCE acceleration, an unsupported frame, no used axis or a
    non-finite used field."""
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    if frame not in SUPPORTED_FRAMES:
        raise SetpointRejected("setpoint_bad_frame")
    position = _pick((msg.x, msg.y, msg.z), mask, IGNORE_POSITION)
    velocity = _pick((msg.vx, msg.vy, msg.vz), mask, IGNORE_VELOCITY)
    accel = _pick((msg.afx, msg.afy, msg.afz), mask, IGNORE_ACCEL)
    yaw = NAN if mask & IGNORE_YAW else float(msg.yaw)
    yaw_rate = NAN if mask & IGNORE_YAW_RATE else float(msg.yaw_rate)
    used = [*position, *velocity, *accel, yaw, yaw_rate]
    given = [
        (mask & bit) == 0
        for bit in (*IGNORE_POSITION, *IGNORE_VELOCITY, *IGNORE_ACCEL, IGNORE_YAW, IGNORE_YAW_RATE)
    ]
    if any(g and not math.isfinite(v) for g, v in zip(given, used, strict=True)):
        raise SetpointRejected("setpoint_non_finite")
    uses_accel = not all(math.isnan(v) for v in accel)
    if uses_accel and mask & FORCE_SET:
        raise SetpointRejected("setpoint_force")
    if all(math.isnan(v) for v in (*position, *velocity, *accel)):
        raise SetpointRejected("setpoint_empty")
    if frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
        velocity = _rotate_yaw(velocity, yaw_now)
        accel = _rotate_yaw(accel, yaw_now)
        offset = _rotate_yaw(position, yaw_now)
        position = _offset(offset, position_now)
    elif frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED:
        position = _offset(position, position_now)
    return Setpoint(position=position, velocity=velocity, acceleration=accel, yaw=yaw,
                    yaw_rate=yaw_rate)


def _offset(offset: Vec3, origin: Vec3) -> Vec3:
    return offset[0] + origin[0], offset[1] + origin[1], offset[2] + origin[2]
