"""The airframe of one simulated multirotor: a 3-D double integrator in local NED.

Frame: local NED about the vehicle's own home (x north, y east, z down, metres; the
ground is z = 0, so flying means z < 0), as PX4's LOCAL_POSITION_NED. Yaw is radians
clockwise from north.

Model per step `dt` (semi-implicit Euler):
  a_cmd  <- commanded acceleration clipped to MPC_ACC_HOR_MAX (horizontal norm),
            MPC_ACC_UP_MAX / MPC_ACC_DOWN_MAX (vertical)
  a     += (a_cmd - a) * (1 - exp(-dt / tau))      first-order lag (tau default 0.1 s)
  v     += (a + wind) * dt, then clipped to MPC_XY_VEL_MAX and MPC_Z_VEL_MAX_UP/_DN
  p     += v * dt, then the ground: z <= 0; touching it stops the vertical motion and,
            unless the command lifts off, the horizontal motion too (no sliding).
Disarmed in the air there is no thrust: the vehicle falls at g until it hits the ground.

Wind is the disturbance *acceleration* it causes (m/s^2, NED; the stub has no
aerodynamics): a steady part plus gusts, a seeded Ornstein-Uhlenbeck process per axis.
Plain floats instead of numpy: a (3,) numpy op costs ~1 us, and 20 vehicles x 100 Hz
of tiny steps is faster without it.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

GRAVITY = 9.80665  # m/s^2
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class WindConfig:
    """Wind as a disturbance acceleration in NED, m/s^2.

    steady: constant part; gust_std: standard deviation of the gust part per axis;
    gust_tau: gust correlation time, s; seed: seeds the gust process.
    """

    steady: Vec3 = (0.0, 0.0, 0.0)
    gust_std: float = 0.0
    gust_tau: float = 2.0
    seed: int = 0


@dataclass(frozen=True)
class Limits:
    """Kinematic limits from the parameter table (m/s, m/s^2, all >= 0)."""

    xy_vel_max: float
    z_vel_max_up: float
    z_vel_max_dn: float
    acc_hor_max: float
    acc_up_max: float
    acc_down_max: float


class Wind:
    """Steady wind plus seeded gusts (an Ornstein-Uhlenbeck process per axis)."""

    def __init__(self, config: WindConfig | None = None) -> None:
        self.config = config or WindConfig()
        self._rng = random.Random(self.config.seed)
        self._gust = [0.0, 0.0, 0.0]

    def step(self, dt: float) -> Vec3:
        """Advance the gusts by `dt` s and return the disturbance acceleration, m/s^2 NED."""
        cfg = self.config
        if cfg.gust_std > 0.0 and cfg.gust_tau > 0.0:
            decay = math.exp(-dt / cfg.gust_tau)
            spread = cfg.gust_std * math.sqrt(1.0 - decay * decay)
            self._gust = [g * decay + spread * self._rng.gauss(0.0, 1.0) for g in self._gust]
        s = cfg.steady
        return (s[0] + self._gust[0], s[1] + self._gust[1], s[2] + self._gust[2])


def clip_acceleration(accel: Vec3, limits: Limits) -> Vec3:
    """Clip a commanded NED acceleration to the horizontal and vertical limits."""
    ax, ay, az = accel
    horizontal = math.hypot(ax, ay)
    if horizontal > limits.acc_hor_max > 0.0:
        scale = limits.acc_hor_max / horizontal
        ax, ay = ax * scale, ay * scale
    az = min(max(az, -limits.acc_up_max), limits.acc_down_max)
    return ax, ay, az


class Airframe:
    """Position, velocity, (lagged) thrust acceleration and yaw of one vehicle, NED."""

    def __init__(self, lag_tau: float = 0.1, wind: WindConfig | None = None) -> None:
        if lag_tau < 0.0:
            raise ValueError("lag_tau must be >= 0")
        self.lag_tau = lag_tau
        self.position: list[float] = [0.0, 0.0, 0.0]
        self.velocity: list[float] = [0.0, 0.0, 0.0]
        self.thrust_accel: list[float] = [0.0, 0.0, 0.0]  # lagged commanded accel, m/s^2
        self.yaw = 0.0  # rad, clockwise from north, in (-pi, pi]
        self.yaw_rate = 0.0  # rad/s
        self.on_ground = True
        self.last_impact_speed = 0.0  # m/s, vertical speed at the last touchdown
        self.wind = Wind(wind)

    def set_wind(self, config: WindConfig | None) -> None:
        self.wind = Wind(config)

    def step(self, dt: float, accel_cmd: Vec3, yaw_rate_cmd: float, limits: Limits,
             thrust: bool) -> None:
        """Advance by `dt` s under a commanded NED acceleration (m/s^2) and yaw rate
        (rad/s). `thrust` is False when disarmed: no thrust, gravity only."""
        p, v, a = self.position, self.velocity, self.thrust_accel
        if thrust:
            target = clip_acceleration(accel_cmd, limits)
            blend = 1.0 if self.lag_tau <= 0.0 else 1.0 - math.exp(-dt / self.lag_tau)
            for k in range(3):
                a[k] += (target[k] - a[k]) * blend
            self.yaw_rate = yaw_rate_cmd
            lifting = target[2] < 0.0
        else:
            a[0] = a[1] = a[2] = 0.0
            self.yaw_rate = 0.0
            lifting = False
        gust = self.wind.step(dt)
        if self.on_ground and not lifting:
            gust = (0.0, 0.0, 0.0)  # friction holds a vehicle that sits on the ground
        gravity = 0.0 if thrust else GRAVITY
        v[0] += (a[0] + gust[0]) * dt
        v[1] += (a[1] + gust[1]) * dt
        v[2] += (a[2] + gust[2] + gravity) * dt
        if thrust:
            horizontal = math.hypot(v[0], v[1])
            if horizontal > limits.xy_vel_max:
                scale = limits.xy_vel_max / horizontal
                v[0] *= scale
                v[1] *= scale
            v[2] = min(max(v[2], -limits.z_vel_max_up), limits.z_vel_max_dn)
        p[0] += v[0] * dt
        p[1] += v[1] * dt
        p[2] += v[2] * dt
        if p[2] >= 0.0:
            if not self.on_ground:
                self.last_impact_speed = max(v[2], 0.0)
            p[2] = 0.0
            v[2] = min(v[2], 0.0)
            if not lifting:
                v[0] = v[1] = v[2] = 0.0
            self.on_ground = v[2] >= 0.0
        else:
            self.on_ground = False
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


def wrap_pi(angle: float) -> float:
    """Angle wrapped into (-pi, pi]."""
    wrapped = math.fmod(angle + math.pi, 2.0 * math.pi)
    if wrapped <= 0.0:
        wrapped += 2.0 * math.pi
    return wrapped - math.pi
