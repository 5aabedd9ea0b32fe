"""The flight state machine of one vehicle: arming, modes, failsafes, battery, physics.

No sockets and no clocks here: the caller passes `now` (s, monotonic) and steps it at
the physics rate. Positions are local NED about the vehicle's home (z = 0 is the
ground); results are MAV_RESULT codes as PX4 returns them. What each mode flies to is
the navigator's (`sitl.navigator`), when it disarms by itself `sitl.auto_disarm`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.sitl.auto_disarm import AutoDisarm
from visswarm_fly.sitl.control import NAN, Setpoint, hold_at
from visswarm_fly.sitl.modes import FlightMode
from visswarm_fly.sitl.navigator import Navigator
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.sitl.physics import Airframe, Limits, Vec3, WindConfig

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED

HARD_LANDING_MPS = 1.5  # m/s touchdown speed counted as a hard landing


class StepStart(NamedTuple):
    """What `FlightModel.start_step` leaves for `end_step`: the yaw rate commanded (rad/s),
    whether there was thrust, whether the vehicle stood on the ground."""

    yaw_rate: float
    thrust: bool
    on_ground: bool


@dataclass(frozen=True)
class BatteryConfig:
    """A 4S battery that drains linearly with armed time."""

    cells: int = 4
    endurance_s: float = 1200.0  # s of armed time from full to empty
    capacity_mah: float = 5000.0


class FlightModel:
    """Arming, flight modes, failsafes and the airframe of one vehicle."""

    def __init__(self, params: ParameterTable, lag_tau: float = 0.1,
                 wind: WindConfig | None = None, battery: BatteryConfig | None = None) -> None:
        self.params = params
        self.body = Airframe(lag_tau=lag_tau, wind=wind)
        self.battery = battery or BatteryConfig()
        self.mode = FlightMode.LOITER  # PX4 without RC boots into Hold
        self.armed = False
        self.armed_seconds = 0.0  # total armed time, drains the battery
        self.auto_disarm = AutoDisarm()
        self.setpoint = Setpoint()
        self.setpoint_time: float | None = None  # last valid offboard setpoint, s
        self.navigator = Navigator()
        self.notices: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) for STATUSTEXT
        self.events: dict[str, int] = {}  # counted happenings, e.g. "offboard_lost"
        self._limits: tuple[int, Limits] | None = None  # (params.version, its limits)

    # -- queries ---------------------------------------------------------------
    @property
    def on_ground(self) -> bool:
        return self.body.on_ground

    @property
    def battery_remaining(self) -> float:
        """Remaining charge, 0..1."""
        left = 1.0 - self.armed_seconds / self.battery.endurance_s
        return left if left > 0.0 else 0.0  # max(0.0, left): read at every telemetry

    @property
    def armable(self) -> bool:
        """PX4's pre-arm checks: here only a battery that is not nearly empty."""
        return self.battery_remaining > 0.05

    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        if self.on_ground:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.armed and self.mode is FlightMode.TAKEOFF:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.armed and self.navigator.landing(self.mode):
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def limits(self) -> Limits:
        """The speed and acceleration limits of the parameters in force (read once per
        change of a parameter, not every physics step)."""
        p = self.params
        if self._limits is None or self._limits[0] != p.version:
            self._limits = (p.version, Limits(
                p["MPC_XY_VEL_MAX"], p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"],
                p["MPC_ACC_HOR_MAX"], p["MPC_ACC_UP_MAX"], p["MPC_ACC_DOWN_MAX"]))
        return self._limits[1]

    def offboard_streaming(self, now: float) -> bool:
        """Setpoints arrived within COM_OF_LOSS_T (PX4's offboard-available check)."""
        if self.setpoint_time is None:
            return False
        timeout = self.params["COM_OF_LOSS_T"]  # at least 0.05 s (checked every step)
        return now - self.setpoint_time <= (0.05 if timeout < 0.05 else timeout)

    # -- commands --------------------------------------------------------------
    def arm(self, now: float) -> int:
        if self.armed:
            return ACCEPTED
        if not self.armable:
            self.notice(mavlink.MAV_SEVERITY_CRITICAL, "Arming denied: battery low")
            return TEMPORARILY_REJECTED
        if self.mode is FlightMode.OFFBOARD and not self.offboard_streaming(now):
            self.notice(mavlink.MAV_SEVERITY_CRITICAL, "Arming denied: no offboard signal")
            return TEMPORARILY_REJECTED
        self.armed = True
        self.auto_disarm.armed(now, self.on_ground)
        if self.mode in (FlightMode.LOITER, FlightMode.POSCTL):
            self._enter_hold(self.mode)
        self.notice(mavlink.MAV_SEVERITY_INFO, "Armed by external command")
        return ACCEPTED

    def disarm(self, force: bool, reason: str = "external command") -> int:
        if not self.armed:
            return ACCEPTED
        if not self.on_ground and not force:
            self.notice(mavlink.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return TEMPORARILY_REJECTED
        self.armed = False
        self.notice(mavlink.MAV_SEVERITY_INFO, f"Disarmed by {reason}")
        return ACCEPTED

    def takeoff(self, altitude_amsl: float, home_alt: float) -> int:
        """Climb vertically to `altitude_amsl` (NaN: MIS_TAKEOFF_ALT above home, which is
        also the minimum), then LOITER there. DENIED above GF_MAX_VER_DIST over home."""
        if not self.armed:
            self.notice(mavlink.MAV_SEVERITY_CRITICAL, "Takeoff denied: disarmed")
            return TEMPORARILY_REJECTED
        minimum = self.params["MIS_TAKEOFF_ALT"]
        ceiling = self.params["GF_MAX_VER_DIST"]
        if math.isfinite(altitude_amsl) and altitude_amsl - home_alt > ceiling:
            self.notice(mavlink.MAV_SEVERITY_CRITICAL,
                        f"Takeoff denied: above the {ceiling:.0f} m ceiling (GF_MAX_VER_DIST)")
            return DENIED
        height = minimum if not math.isfinite(altitude_amsl) else max(
            altitude_amsl - home_alt, minimum
        )
        self.navigator.start_takeoff(self.body, height)
        self.mode = FlightMode.TAKEOFF
        self.notice(mavlink.MAV_SEVERITY_INFO, f"Takeoff to {height:.1f} m above home")
        return ACCEPTED

    def set_mode(self, mode: FlightMode, now: float, home_alt: float) -> int:
        if mode is self.mode:
            return ACCEPTED
        if mode is FlightMode.OFFBOARD:
            if not self.offboard_streaming(now):
                self.notice(mavlink.MAV_SEVERITY_CRITICAL, "Switching to Offboard denied: "
                            "no setpoints")
                return TEMPORARILY_REJECTED
            self.mode = mode
            return ACCEPTED
        if mode is FlightMode.TAKEOFF:
            return self.takeoff(NAN, home_alt)
        if mode is FlightMode.RTL:
            return self.return_to_launch()
        if mode is FlightMode.LAND:
            self._enter_land()
            return ACCEPTED
        self._enter_hold(mode)
        return ACCEPTED

    def land(self) -> int:
        self._enter_land()
        return ACCEPTED

    def return_to_launch(self) -> int:
        """Climb to max(height, RTL_RETURN_ALT), fly home, land; refused on the ground."""
        if not self.armed or self.on_ground:
            return TEMPORARILY_REJECTED
        self._enter_rtl()
        return ACCEPTED

    def reposition(self, target: Vec3) -> int:
        """Fly to and hold a local NED point (DO_REPOSITION): LOITER there."""
        if not self.armed or self.on_ground:
            return TEMPORARILY_REJECTED
        self.mode = FlightMode.LOITER
        self.navigator.hold = hold_at(target, self.body.yaw)
        return ACCEPTED

    def offboard_setpoint(self, setpoint: Setpoint, now: float) -> None:
        self.setpoint = setpoint
        self.setpoint_time = now

    # -- time step -------------------------------------------------------------
    def step(self, now: float, dt: float) -> None:
        """Advance mode logic, failsafes and physics by `dt` s ending at `now`."""
        started = self.start_step(now)
        self.body.fly(dt)
        self.end_step(now, dt, started)

    def start_step(self, now: float) -> StepStart:
        """`step` up to the physics: mode logic and failsafes at `now`, the command given to
        the airframe (`Airframe.command`); what `end_step` needs after the physics."""
        if self.mode is FlightMode.OFFBOARD and not self.offboard_streaming(now):
            self._offboard_lost()
        accel, yaw_rate = self._command()
        started = StepStart(yaw_rate, self.armed, self.body.on_ground)
        self.body.command(accel, self.limits(), thrust=self.armed)
        return started

    def end_step(self, now: float, dt: float, started: StepStart) -> None:
        """`step` after the physics (`dt` s ending at `now`): yaw, landing, mode progress."""
        self.body.turn(dt, started.yaw_rate, started.thrust)
        was_on_ground = started.on_ground
        if self.body.on_ground and not was_on_ground and (
            self.body.last_impact_speed > HARD_LANDING_MPS
        ):
            self.count("hard_landing")
            self.notice(mavlink.MAV_SEVERITY_CRITICAL,
                        f"Hard landing at {self.body.last_impact_speed:.1f} m/s")
        if self.armed:
            self.armed_seconds += dt
            self._auto_disarm(now)
        if self.mode is FlightMode.TAKEOFF and self.navigator.takeoff_reached(self.body):
            self._enter_hold(FlightMode.LOITER, at=(self.navigator.hold.position))
        elif self.mode is FlightMode.RTL:
            self.navigator.rtl_progress(self.body)

    def _command(self) -> tuple[Vec3, float]:
        if not self.armed:
            return (0.0, 0.0, 0.0), 0.0
        return self.navigator.command(self.mode, self.setpoint, self.body, self.params)

    def _auto_disarm(self, now: float) -> None:
        due = self.auto_disarm.due(now, self.on_ground, self.params)
        if due is not None:
            reason, event = due
            self.disarm(force=True, reason=reason)
            self.count(event)

    def _offboard_lost(self) -> None:
        self.count("offboard_lost")
        action = int(self.params["COM_OBL_RC_ACT"])
        self.notice(mavlink.MAV_SEVERITY_WARNING, "Failsafe: offboard signal lost")
        if action == 3 and self.armed and not self.on_ground:
            self._enter_rtl()
        elif action == 4:
            self._enter_land()
        elif action in (0, 1, 2):
            self._enter_hold(FlightMode.POSCTL)
        else:
            self._enter_hold(FlightMode.LOITER)

    def _enter_hold(self, mode: FlightMode, at: Vec3 | None = None) -> None:
        self.mode = mode
        self.navigator.hold_here(self.body, at)

    def _enter_land(self) -> None:
        self.mode = FlightMode.LAND
        self.navigator.hold_here(self.body)

    def _enter_rtl(self) -> None:
        self.mode = FlightMode.RTL
        self.navigator.start_rtl(self.body, self.params["RTL_RETURN_ALT"])

    # -- bookkeeping -----------------------------------------------------------
    def notice(self, severity: int, text: str) -> None:
        self.notices.append((severity, text))

    def count(self, event: str) -> None:
        self.events[event] = self.events.get(event, 0) + 1

    def set_state(self, position: Vec3, velocity: Vec3 = (0.0, 0.0, 0.0),
                  yaw: float = 0.0) -> None:
        """Teleport (tests and scenario setup): place the airframe, keep mode/arming."""
        self.body.position = list(position)
        self.body.velocity = list(velocity)
        self.body.yaw = yaw
        self.body.on_ground = position[2] >= 0.0
        if self.mode in (FlightMode.LOITER, FlightMode.POSCTL):
            self._enter_hold(self.mode)
