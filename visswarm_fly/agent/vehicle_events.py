"""What the vehicle did, from its telemetry: a pure function of the snapshot and the state.

The control loop asks `vehicle_event()` once per tick, while the autopilot link is up
(`autopilot_link` decides that), and feeds the answer to the lifecycle:

- taking off, in the air at ≥ `AIRBORNE_FRACTION` of the take-off altitude and the
  autopilot out of its TAKEOFF mode (it holds): `AIRBORNE`;
- in the air (or landing) and disarmed, or landing and no longer in the air: `LANDED`;
- the loop commanding goto/swarm (`decisions.setpoint_authority`): the autopilot reports
  OFFBOARD (`OFFBOARD_CONFIRMED`), or, after it had, any other mode (`OFFBOARD_LOST`: the
  autopilot or a pilot took over).
"""

from __future__ import annotations

from enum import StrEnum

from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.decisions import lifecycle as lc
from visswarm_fly.decisions.setpoint_authority import SetpointAuthority, lifecycle_commands

AIRBORNE_FRACTION = 0.9  # of the take-off altitude at which take-off counts as done


class VehicleEvent(StrEnum):
    AIRBORNE = "airborne"
    LANDED = "landed"
    OFFBOARD_CONFIRMED = "offboard_confirmed"
    OFFBOARD_LOST = "offboard_lost"


def vehicle_event(
    state: lc.State,
    s: VehicleSnapshot,
    takeoff_altitude: float,
    authority: SetpointAuthority,
) -> VehicleEvent | None:
    """The event the snapshot `s` shows in lifecycle `state` (take-off altitude m above home;
    `authority`: whether the loop commands and the autopilot confirmed OFFBOARD)."""
    if state is lc.State.TAKING_OFF:
        climbed = s.relative_alt >= AIRBORNE_FRACTION * takeoff_altitude
        if s.in_air and climbed and s.flight_mode != "TAKEOFF":
            return VehicleEvent.AIRBORNE
        return None
    if (state in lc.AIRBORNE or state is lc.State.LANDING) and (
        not s.armed or (state is lc.State.LANDING and not s.in_air)
    ):
        return VehicleEvent.LANDED
    if authority.commanding and lifecycle_commands(state):
        if s.flight_mode == "OFFBOARD":
            return None if authority.offboard_confirmed else VehicleEvent.OFFBOARD_CONFIRMED
        if authority.offboard_confirmed:
            return VehicleEvent.OFFBOARD_LOST
    return None
