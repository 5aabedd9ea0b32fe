"""PX4's automatic disarming of one armed vehicle on the ground.

COM_DISARM_PRFLT s after arming when the vehicle has not left the ground since, and
COM_DISARM_LAND s after it landed (a parameter of 0 or less: never). Times in s on the
caller's monotonic clock.
"""

from __future__ import annotations

from visswarm_fly.sitl.params import ParameterTable


class AutoDisarm:
    """The landing detector's memory since the last arming: when it armed, whether it has
    flown, since when it stands on the ground after a flight."""

    def __init__(self) -> None:
        self.arm_time = 0.0
        self.has_flown = False  # since the last arming
        self.landed_since: float | None = None

    def armed(self, now: float, on_ground: bool) -> None:
        """The vehicle armed at `now`, on the ground or not."""
        self.arm_time = now
        self.has_flown = not on_ground
        self.landed_since = None

    def due(self, now: float, on_ground: bool, params: ParameterTable) -> tuple[str, str] | None:
        """One armed step at `now`: (the disarm reason, the event to count) when the vehicle
        disarms now, else None."""
        if not on_ground:
            self.has_flown = True
            self.landed_since = None
            return None
        if self.has_flown and self.landed_since is None:
            self.landed_since = now
        p = params
        if not self.has_flown:
            if 0.0 < p["COM_DISARM_PRFLT"] < now - self.arm_time:
                return "auto preflight disarming", "auto_disarm_preflight"
        elif self.landed_since is not None and 0.0 < p["COM_DISARM_LAND"] < (
            now - self.landed_since
        ):
            return "auto disarm on land", "auto_disarm_land"
        return None
