"""Where the flight modes steer one vehicle (PX4's navigator): the hold point, the takeoff
height, the phases of return-to-launch, and the command each mode gives the airframe.

The flight model (`sitl.flight.FlightModel`) decides which mode flies; the navigator keeps
what that mode flies to. Positions are local NED about the vehicle's home (m, z = 0 is the
ground, negative up), yaw rad clockwise from north.
"""

from __future__ import annotations

import math

from visswarm_fly.sitl.control import NAN, Setpoint, descent_speed, hold_at, track
from visswarm_fly.sitl.modes import FlightMode
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.sitl.physics import Airframe, Vec3

TAKEOFF_DONE_M = 0.15  # m from the takeoff altitude at which TAKEOFF hands over to LOITER
RTL_AT_ALT_M = 0.3  # m from the return altitude at which RTL starts flying home
RTL_OVER_HOME_M = 0.5  # m from home at which RTL starts descending


class Navigator:
    """The targets of the auto modes: `hold` (LOITER, POSCTL, TAKEOFF, LAND and each RTL
    phase fly to it), `takeoff_z` (m, NED) and the RTL phase ("climb" to `rtl_z` m NED,
    "return" over home, "land")."""

    def __init__(self) -> None:
        self.hold: Setpoint = hold_at((0.0, 0.0, 0.0), 0.0)
        self.takeoff_z = 0.0
        self.rtl_phase = "climb"
        self.rtl_z = 0.0

    def hold_here(self, body: Airframe, at: Vec3 | None = None) -> None:
        """Hold `at` (None: where the airframe is) with the airframe's yaw."""
        p = body.position
        self.hold = hold_at(at if at is not None else (p[0], p[1], p[2]), body.yaw)

    def start_takeoff(self, body: Airframe, height: float) -> None:
        """Climb straight up to `height` m above home."""
        p = body.position
        self.takeoff_z = -height
        self.hold = hold_at((p[0], p[1], -height), body.yaw)

    def takeoff_reached(self, body: Airframe) -> bool:
        """Whether the airframe is within TAKEOFF_DONE_M of the takeoff height."""
        return abs(body.position[2] - self.takeoff_z) < TAKEOFF_DONE_M

    def start_rtl(self, body: Airframe, return_altitude: float) -> None:
        """Climb to max(height, `return_altitude` m above home), the first RTL phase."""
        p = body.position
        self.rtl_phase = "climb"
        self.rtl_z = -max(-p[2], return_altitude)
        self.hold = hold_at((p[0], p[1], self.rtl_z), body.yaw)

    def rtl_progress(self, body: Airframe) -> None:
        """The next RTL phase once the airframe reached the current one's target."""
        p = body.position
        if self.rtl_phase == "climb" and abs(p[2] - self.rtl_z) < RTL_AT_ALT_M:
            self.rtl_phase = "return"
            self.hold = hold_at((0.0, 0.0, self.rtl_z), body.yaw)
        elif self.rtl_phase == "return" and math.hypot(p[0], p[1]) < RTL_OVER_HOME_M:
            self.rtl_phase = "land"
            self.hold = hold_at((0.0, 0.0, p[2]), body.yaw)

    def landing(self, mode: FlightMode) -> bool:
        """Whether `mode` descends to the ground now: LAND, or RTL in its last phase."""
        return mode is FlightMode.LAND or (mode is FlightMode.RTL and self.rtl_phase == "land")

    def command(self, mode: FlightMode, offboard: Setpoint, body: Airframe,
                params: ParameterTable) -> tuple[Vec3, float]:
        """The acceleration (m/s², NED) and yaw rate (rad/s) an armed vehicle in `mode`
        flies; `offboard` is the last offboard setpoint."""
        if mode is FlightMode.OFFBOARD:
            return track(offboard, body, params)
        if mode is FlightMode.TAKEOFF:
            return track(self.hold, body, params, climb_speed=params["MPC_TKO_SPEED"])
        if self.landing(mode):
            hp = self.hold.position
            land = Setpoint(position=(hp[0], hp[1], NAN),
                            velocity=(NAN, NAN, descent_speed(body, params)), yaw=self.hold.yaw)
            return track(land, body, params, descent_speed=descent_speed(body, params))
        if mode is FlightMode.RTL:
            return track(self.hold, body, params, xy_speed=params["MPC_XY_CRUISE"])
        return track(self.hold, body, params)
