"""Frames at the MAVLink edge: ENU commands become the right NED setpoints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visswarm_fly.agent.setpoints import (
    MASK_ACCEL_YAW_RATE,
    MASK_POSITION_YAW_RATE,
    MASK_VELOCITY_YAW_RATE,
    Limits,
    acceleration_setpoint,
    position_setpoint,
)

LIMITS = Limits(max_accel=3.0, max_speed=3.0, max_yaw_rate=1.0)


def test_east_acceleration_is_ned_east() -> None:
    (n, e, d), yaw_rate = acceleration_setpoint([1.0, 0.0, 0.0], [0, 0, 0], 0.0, LIMITS)
    assert (n, e, d) == (0.0, 1.0, -0.0) and yaw_rate == 0.0


def test_north_and_up() -> None:
    (n, e, d), _ = acceleration_setpoint([0.0, 2.0, 1.0], [0, 0, 0], 0.0, LIMITS)
    assert (n, e, d) == pytest.approx((2.0, 0.0, -1.0))


def test_ccw_heading_rate_is_negative_ned_yaw_rate() -> None:
    _, yaw_rate = acceleration_setpoint([0, 0, 0], [0, 0, 0], 0.2, LIMITS)
    assert yaw_rate == pytest.approx(-0.2)
    _, capped = acceleration_setpoint([0, 0, 0], [0, 0, 0], 5.0, LIMITS)
    assert capped == pytest.approx(-1.0)


def test_setpoint_is_clamped_before_it_leaves() -> None:
    (n, e, d), _ = acceleration_setpoint([30.0, 40.0, 0.0], [0, 0, 0], 0.0, LIMITS)
    assert math.hypot(n, e, d) == pytest.approx(3.0)
    (n, e, d), _ = acceleration_setpoint([math.nan, 0, 0], [0, 0, 0], 0.0, LIMITS)
    assert (n, e, d) == (0.0, 0.0, 0.0)


def test_position_target_relative_to_vehicle_home() -> None:
    # The vehicle is at ENU (10, 0, 5) about the mission origin and at NED (0, 4, -5)
    # about its own home; a target 3 m north and 2 m up of it:
    target = position_setpoint([10.0, 3.0, 7.0], [10.0, 0.0, 5.0], [0.0, 4.0, -5.0])
    np.testing.assert_allclose(target, [3.0, 4.0, -7.0])


def test_type_masks_use_accel_or_position_or_velocity_with_yaw_rate() -> None:
    ignore_pos, ignore_vel, ignore_acc, ignore_yaw, ignore_rate = 7, 56, 448, 1024, 2048
    assert ignore_pos | ignore_vel | ignore_yaw == MASK_ACCEL_YAW_RATE
    assert ignore_vel | ignore_acc | ignore_yaw == MASK_POSITION_YAW_RATE
    assert ignore_pos | ignore_acc | ignore_yaw == MASK_VELOCITY_YAW_RATE
    for mask in (MASK_ACCEL_YAW_RATE, MASK_POSITION_YAW_RATE, MASK_VELOCITY_YAW_RATE):
        assert not mask & ignore_rate
