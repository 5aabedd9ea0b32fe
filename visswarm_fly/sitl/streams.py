"""When one vehicle's telemetry streams are due: per MAVLink message id its interval and
its next send time (s, the fleet's monotonic clock).

The intervals start at the default rates (Hz, `telemetry.DEFAULT_RATES_HZ`, ADSB_VEHICLE
at the traffic script's rate) and SET_MESSAGE_INTERVAL changes them (`sitl.commands`).
"""

from __future__ import annotations

from collections.abc import Iterator

from visswarm_fly.sitl.telemetry import DEFAULT_RATES_HZ
from visswarm_fly.sitl.traffic import ADSB_VEHICLE

STREAM_CATCH_UP_S = 0.25


class StreamSchedule:
    """The streams of vehicle `sysid`, booted at `boot_time` (s); `traffic_rate_hz` is the
    rate of each outsider's ADSB_VEHICLE (None: no traffic, no such stream)."""

    def __init__(self, sysid: int, boot_time: float, traffic_rate_hz: float | None) -> None:
        self.default_rates_hz = dict(DEFAULT_RATES_HZ)  # msgid -> Hz
        if traffic_rate_hz is not None:
            self.default_rates_hz[ADSB_VEHICLE] = traffic_rate_hz
        self.intervals: dict[int, float] = {  # msgid -> s (0: off)
            msgid: (1.0 / hz if hz > 0 else 0.0) for msgid, hz in self.default_rates_hz.items()
        }
        # Stagger the streams of different vehicles so their packets do not all leave at once.
        phase = (sysid * 0.0037) % 0.02
        self.next_due: dict[int, float] = {msgid: boot_time + phase for msgid in self.intervals}

    def due(self, now: float) -> Iterator[int]:
        """The streams due at `now`, one message each: each is rescheduled after the caller
        sent it. A stream a little behind (the process was starved of CPU for a moment)
        catches up over the next calls; one further behind than STREAM_CATCH_UP_S drops
        the backlog."""
        for msgid, interval in self.intervals.items():
            if interval <= 0.0 or now < self.next_due[msgid]:
                continue
            yield msgid
            due = self.next_due[msgid] + interval
            self.next_due[msgid] = due if due > now - STREAM_CATCH_UP_S else now + interval
