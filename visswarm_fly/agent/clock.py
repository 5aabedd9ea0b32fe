"""The agent's synchronised clock: unix time the whole swarm agrees on (pose stamps, ages).

Two sources (`--clock`):

- `autopilot` (the default): the autopilot's GNSS time. PX4 sends MAVLink SYSTEM_TIME
  (`time_unix_usec`, 1 Hz by default; the SITL stub sends it the same way); MAVSDK hands it
  on as telemetry's `unix_epoch_time`. Each message gives one sample of the offset
  autopilot − host (s); `ClockOffset` keeps the last `window` samples and takes the largest
  as the estimate (the sample least delayed on its way here: every delay makes the sample
  smaller), and the spread (largest − median) as its uncertainty. The synchronised clock is
  then the host clock + that offset. No sample yet: no estimate, and the agent refuses
  `swarm on`/`resume` (`clock_blocker`).
- `host`: the host clock as it is, for a host told to be NTP/PTP-synchronised. The offset to
  the autopilot's time is still measured when SYSTEM_TIME arrives and reported; a host clock
  further than the bound from it is refused the same way (one of the two clocks is wrong).

`ClockOffset` and `clock_blocker` are pure (times passed in); `SwarmClock` is the shell that
reads the host clock and takes samples from MAVSDK's thread.
"""

from __future__ import annotations

import statistics
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

ClockSource = Literal["autopilot", "host"]
CLOCK_SOURCES: tuple[str, ...] = ("autopilot", "host")


@dataclass(frozen=True)
class ClockEstimate:
    """The offset autopilot − host (s; add it to the host clock), its uncertainty (s), and
    how many samples made it. `offset` None: no sample yet."""

    offset: float | None
    spread: float | None
    samples: int


class ClockOffset:
    """Offset samples (autopilot time − host time at receipt, s) -> `ClockEstimate`."""

    def __init__(self, window: int = 10) -> None:
        self._samples: deque[float] = deque(maxlen=window)
        self.count = 0
        self._estimate: ClockEstimate | None = None

    def add(self, autopilot_unix: float, host_unix: float) -> None:
        """One SYSTEM_TIME: the autopilot's unix time (s) and the host's when it arrived."""
        self._samples.append(autopilot_unix - host_unix)
        self.count += 1
        self._estimate = None

    def estimate(self) -> ClockEstimate:
        """The best offset seen in the window (the least delayed sample) and its spread
        about the median; computed once per sample (it is read every tick)."""
        if self._estimate is None:
            if not self._samples:
                return ClockEstimate(None, None, 0)
            best = max(self._samples)
            spread = best - statistics.median(self._samples)
            self._estimate = ClockEstimate(best, spread, self.count)
        return self._estimate


CLOCK_NONE = "no time from the autopilot yet (SYSTEM_TIME): clock not synchronised"


def clock_blocker(source: ClockSource, estimate: ClockEstimate, bound: float) -> str:
    """Why the clock is not good enough to swarm with ("" when it is). `bound`: s, the
    mission's `flight.max_clock_offset`.

    autopilot: refused without an estimate, or when its uncertainty exceeds the bound.
    host: refused when the measured offset to the autopilot's time exceeds the bound (no
    measurement: the host's synchronisation is taken on trust, as `--clock host` says)."""
    if source == "autopilot":
        if estimate.offset is None or estimate.spread is None:
            return CLOCK_NONE
        if estimate.spread > bound:
            return (
                f"clock offset uncertain: ±{estimate.spread:.3f} s > "
                f"flight.max_clock_offset {bound:g} s"
            )
        return ""
    if estimate.offset is not None and abs(estimate.offset) > bound:
        return (
            f"host clock {estimate.offset:+.3f} s off the autopilot's time > "
            f"flight.max_clock_offset {bound:g} s"
        )
    return ""


class SwarmClock:
    """The synchronised unix time (s) of `source`; `on_autopilot_time` takes SYSTEM_TIME
    samples (from any thread)."""

    def __init__(self, source: ClockSource = "host", host: Callable[[], float] = time.time) -> None:
        self.source = source
        self._host = host
        self._offset = ClockOffset()
        self._lock = threading.Lock()

    def on_autopilot_time(self, time_unix_usec: int) -> None:
        """MAVSDK's unix_epoch_time callback: the autopilot's time, µs (0: it has none)."""
        if time_unix_usec <= 0:
            return
        host = self._host()
        with self._lock:
            self._offset.add(time_unix_usec / 1e6, host)

    def estimate(self) -> ClockEstimate:
        with self._lock:
            return self._offset.estimate()

    def now(self) -> float:
        """Unix s on the synchronised clock (the host's until the autopilot's time arrives)."""
        if self.source == "autopilot":
            offset = self.estimate().offset
            if offset is not None:
                return self._host() + offset
        return self._host()
