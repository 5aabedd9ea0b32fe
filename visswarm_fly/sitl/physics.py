"""The airframe of one simulated multirotor: a vehicle of the one vehicle model.

The dynamics are `visswarm_fly.dynamics` (the simulator flies the same code; equations in
docs/model.md): a double integrator with a first-order thrust lag (tau default 0.1 s),
PX4's limits (MPC_ACC_HOR_MAX on the horizontal norm, MPC_ACC_UP_MAX / MPC_ACC_DOWN_MAX
vertically; MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP/_DN for the velocity), wind, and a ground
with friction: touching it stops the vertical motion and, unless the command lifts off,
the horizontal motion too (no sliding). Disarmed there is no thrust: the vehicle falls at
g until it hits the ground.

Frame: local NED about the vehicle's own home (x north, y east, z down, metres; the
ground is z = 0, so flying means z < 0), as PX4's LOCAL_POSITION_NED. The model works
with z up: this module negates z (of positions, velocities, commands and wind) at its
edge, an exact operation. Yaw is radians clockwise from north (the model has no yaw).

Wind is the disturbance *acceleration* it causes (m/s^2, NED; the stub has no
aerodynamics): a steady part plus gusts, a seeded Ornstein-Uhlenbeck process per axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from visswarm_fly.dynamics import GRAVITY, ModelConfig, Vehicles, WindConfig
from visswarm_fly.dynamics import Limits as ModelLimits

__all__ = ["GRAVITY", "Airframe", "AirframeSet", "Limits", "Vec3", "WindConfig", "wrap_pi"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Limits:
    """Kinematic limits from the parameter table (m/s, m/s^2, all >= 0)."""

    xy_vel_max: float
    z_vel_max_up: float
    z_vel_max_dn: float
    acc_hor_max: float
    acc_up_max: float
    acc_down_max: float

    def model(self) -> ModelLimits:
        """The same limits for the vehicle model (no 3-D norm limit)."""
        return ModelLimits(
            horizontal_speed=self.xy_vel_max,
            climb_speed=self.z_vel_max_up,
            descent_speed=self.z_vel_max_dn,
            horizontal_accel=self.acc_hor_max,
            up_accel=self.acc_up_max,
            down_accel=self.acc_down_max,
        )


def _up(v: Vec3) -> Vec3:
    """NED <-> the model's z-up frame (x, y kept, z negated; its own inverse)."""
    return (v[0], v[1], 0.0 - v[2])


def _model_wind(wind: WindConfig | None) -> WindConfig | None:
    if wind is None:
        return None
    return WindConfig(_up(wind.steady), wind.gust_std, wind.gust_tau, wind.seed)


class Airframe:
    """Position, velocity, (lagged) thrust acceleration and yaw of one vehicle, NED."""

    def __init__(self, lag_tau: float = 0.1, wind: WindConfig | None = None) -> None:
        if lag_tau < 0.0:
            raise ValueError("lag_tau must be >= 0")
        self.lag_tau = lag_tau
        self.model = Vehicles(
            np.zeros((1, 3)),
            ModelLimits(),
            ModelConfig(lag=lag_tau, wind=_model_wind(wind), ground_friction=True),
        )
        self.yaw = 0.0  # rad, clockwise from north, in (-pi, pi]
        self.yaw_rate = 0.0  # rad/s
        self.row = 0  # this vehicle's row of `model` (and of the command arrays)
        self._command = np.zeros((1, 3))
        self._thrust = np.ones(1, dtype=np.bool_)
        self._own_row: np.ndarray | None = None  # in an `AirframeSet`: the mask of its row
        self._limits: Limits | None = None

    # The state, in NED (lists, as PX4's LOCAL_POSITION_NED fields).
    @property
    def position(self) -> list[float]:
        return list(_up(self.model.p[self.row].tolist()))

    @position.setter
    def position(self, ned: list[float] | Vec3) -> None:
        self.model.p[self.row] = _up((ned[0], ned[1], ned[2]))

    @property
    def velocity(self) -> list[float]:
        return list(_up(self.model.v[self.row].tolist()))

    @velocity.setter
    def velocity(self, ned: list[float] | Vec3) -> None:
        self.model.v[self.row] = _up((ned[0], ned[1], ned[2]))

    @property
    def thrust_accel(self) -> list[float]:
        """The lagged commanded acceleration, m/s^2 NED."""
        return list(_up(self.model.a[self.row].tolist()))

    @property
    def on_ground(self) -> bool:
        return bool(self.model.on_ground[self.row])

    @on_ground.setter
    def on_ground(self, value: bool) -> None:
        self.model.on_ground[self.row] = value

    @property
    def last_impact_speed(self) -> float:
        """m/s, vertical speed at the last touchdown."""
        return float(self.model.impact_speed[self.row])

    def set_wind(self, config: WindConfig | None) -> None:
        if self._own_row is not None and config is not None and config.gusty:
            raise ValueError("an airframe of an AirframeSet flies without gusts")
        self.model.set_wind(self.row, _model_wind(config))

    def step(self, dt: float, accel_cmd: Vec3, yaw_rate_cmd: float, limits: Limits,
             thrust: bool) -> None:
        """Advance by `dt` s under a commanded NED acceleration (m/s^2) and yaw rate
        (rad/s). `thrust` is False when disarmed: no thrust, gravity only."""
        self.command(accel_cmd, limits, thrust)
        self.fly(dt)
        self.turn(dt, yaw_rate_cmd, thrust)

    def command(self, accel_cmd: Vec3, limits: Limits, thrust: bool) -> None:
        """`step` before the model's: the limits, the NED acceleration (m/s^2) and the
        thrust the next step of the model flies."""
        if limits is not self._limits and limits != self._limits:
            self.model.set_limits(self.row, limits.model())
            self._limits = limits
        self._command[self.row] = _up(accel_cmd)
        self._thrust[self.row] = thrust

    def fly(self, dt: float) -> None:
        """`step`'s step of the model, `dt` s under the last `command` (this airframe alone)."""
        self.model.advance(self._command, 1, dt, active=self._own_row, thrust=self._thrust)

    def turn(self, dt: float, yaw_rate_cmd: float, thrust: bool) -> None:
        """`step` after the model's: the yaw, turned by `dt` s at the commanded rate."""
        self.yaw_rate = yaw_rate_cmd if thrust else 0.0
        self.yaw = wrap_pi(self.yaw + self.yaw_rate * dt)

    def tilt(self) -> tuple[float, float]:
        """(roll, pitch) in rad that produce the current thrust acceleration at the
        current yaw (thrust along body -z balances gravity plus the acceleration)."""
        ax, ay, az = self.thrust_accel
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        forward = c * ax + s * ay  # along the nose
        right = -s * ax + c * ay
        up_force = GRAVITY - az  # specific thrust needed against gravity, m/s^2
        if up_force <= 0.1:
            up_force = 0.1
        pitch = math.atan2(-forward, up_force)
        roll = math.atan2(right * math.cos(pitch), up_force)
        return roll, pitch


class AirframeSet:
    """Airframes whose states are rows of one vehicle model (`Vehicles.joined`), advanced by
    one call for them all: each exactly as alone (the model steps every vehicle on its own;
    a fleet of N pays one call a step, not N). Per step: `Airframe.command` each, `advance`,
    `Airframe.turn` each. A member's own `step` still moves only itself. No gusts."""

    def __init__(self, members: list[Airframe]) -> None:
        if any(m._own_row is not None for m in members):
            raise ValueError("an airframe is in one AirframeSet at most")
        n = len(members)
        self.members = members
        self.model = Vehicles.joined([m.model for m in members])
        self._command = np.array([m._command[0] for m in members]).reshape(n, 3)
        self._thrust = np.array([m._thrust[0] for m in members], dtype=np.bool_)
        for row, member in enumerate(members):
            member.model, member.row = self.model, row
            member._command, member._thrust = self._command, self._thrust
            member._own_row = np.arange(n) == row

    def advance(self, dt: float) -> None:
        """One step of `dt` s of every member under the commands given since the last."""
        self.model.advance(self._command, 1, dt, thrust=self._thrust)


def wrap_pi(angle: float) -> float:
    """Angle wrapped into (-pi, pi]."""
    wrapped = math.fmod(angle + math.pi, 2.0 * math.pi)
    if wrapped <= 0.0:
        wrapped += 2.0 * math.pi
    return wrapped - math.pi
