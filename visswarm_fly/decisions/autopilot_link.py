"""Is the autopilot there? A pure monitor of the MAVLink link, with every time passed in.

The link is up while MAVSDK says the system is connected and some telemetry arrived within
`timeout` s. When it goes down the agent enters failsafe (`autopilot link lost`); when it
has looked alive again for `settle` s without a break, it is up again and the agent
decides from the vehicle's then fresh state (airborne: hold; on the ground: idle). The
settle time lets the armed / in-air / flight-mode telemetry of a restarted autopilot
arrive before anything is decided from it. Times are s on one monotonic clock.
"""

from __future__ import annotations

from enum import StrEnum

LINK_TIMEOUT = 1.0  # s without autopilot telemetry: link lost
LINK_SETTLE = 1.0  # s of telemetry without a break before the link counts as back


class LinkChange(StrEnum):
    LOST = "lost"
    REGAINED = "regained"


class AutopilotLink:
    """Up/down state of the autopilot link; `update()` once per control tick."""

    def __init__(self, timeout: float = LINK_TIMEOUT, settle: float = LINK_SETTLE) -> None:
        self.timeout = timeout
        self.settle = settle
        self.up = True  # the agent starts after connecting to a healthy autopilot
        self._alive_since: float | None = None
        self.losses = 0

    def alive(self, now: float, connected: bool, telemetry_stamp: float | None) -> bool:
        """Connected, and telemetry not older than `timeout` s at `now`."""
        return connected and telemetry_stamp is not None and now - telemetry_stamp <= self.timeout

    def update(
        self, now: float, connected: bool, telemetry_stamp: float | None
    ) -> LinkChange | None:
        """The change at `now`, if any: LOST at once, REGAINED after `settle` s alive."""
        alive = self.alive(now, connected, telemetry_stamp)
        if self.up:
            if alive:
                return None
            self.up = False
            self.losses += 1
            self._alive_since = None
            return LinkChange.LOST
        if not alive:
            self._alive_since = None
            return None
        if self._alive_since is None:
            self._alive_since = now
        if now - self._alive_since >= self.settle:
            self.up = True
            return LinkChange.REGAINED
        return None
