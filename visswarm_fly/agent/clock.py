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

A clock that steps or goes past the bound is reported, never left to make everything
silently `stale`: `ClockWatch` (read every control tick) tells each step of the measured
offset larger than `flight.max_clock_offset`, with its size (the autopilot's time jumped
against the host clock, or the host clock against it: a growing offset shows at once, a
shrinking one once the window has forgotten the older samples), and each new problem
`clock_blocker` sees; nothing within the first window (`WINDOW` samples: the estimate
converges). The control loop puts that in the status `last_error` (the ground station's
table shows it) and the log (`clock` events).

`ClockOffset`, `clock_blocker` and `clock_step_text` are pure (times passed in);
`ClockWatch` keeps what it told; `SwarmClock` is the shell that reads the host clock and
takes samples from MAVSDK's thread.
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


WINDOW = 10  # samples (s at SYSTEM_TIME's 1 Hz) the offset estimate is made of


class ClockOffset:
    """Offset samples (autopilot time − host time at receipt, s) -> `ClockEstimate`."""

    def __init__(self, window: int = WINDOW) -> None:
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


def clock_step_text(source: ClockSource, step: float, before: float, after: float) -> str:
    """What a step of `step` s of the offset autopilot − host (from `before` to `after` s)
    means for an agent on clock `source`."""
    change = f"the autopilot's time against the host's, offset {before:+.3f} -> {after:+.3f} s"
    if source == "autopilot":
        return (
            f"clock stepped {step:+.3f} s ({change}), this agent's clock with it: its stamps"
            " and the swarm's differ by as much (messages dropped as stale)"
        )
    return f"clock stepped {step:+.3f} s ({change}); this agent keeps the host clock"


@dataclass(frozen=True)
class ClockNews:
    """What `ClockWatch` tells: `text` for the status `last_error` ("" when a problem is
    over: for the log only), the clock's problem now ("" none), a step's size (s) with the
    offsets before and after it (s; None: no step), and the problem that is over ("")."""

    text: str
    problem: str
    step: float | None = None
    before: float | None = None
    after: float | None = None
    ended: str = ""

    def facts(self) -> dict[str, object]:
        """The fields of the log's `clock` event."""
        facts: dict[str, object] = {"text": self.text, "problem": self.problem}
        if self.step is not None:
            facts.update(step=self.step, offset_before=self.before, offset=self.after)
        if self.ended:
            facts["ended"] = self.ended
        return facts


class ClockWatch:
    """Tells, once each, of the synchronised clock's steps and problems (read every tick).

    A step: the estimated offset moved by more than the bound since the last reading (the
    autopilot's time jumped, or the host clock did; a forward jump shows at once, a
    backward one once the window forgets the older samples, `ClockOffset`). A problem:
    `clock_blocker`'s reason, told when it appears, and its end (for the log). Nothing is
    told before `settle` samples (the estimate's first window: it converges to the least
    delayed sample, and a busy start-up delays the first ones)."""

    def __init__(self, settle: int = WINDOW) -> None:
        self.settle = settle
        self._offset: float | None = None  # s, at the last reading
        self._problem = ""

    def update(
        self, source: ClockSource, estimate: ClockEstimate, bound: float
    ) -> ClockNews | None:
        """News of this reading (`bound`: s, `flight.max_clock_offset`), or None."""
        if estimate.samples < self.settle:
            return None
        before = self._offset
        after = self._offset = estimate.offset
        step = None
        if before is not None and after is not None and abs(after - before) > bound:
            step = after - before
        problem = clock_blocker(source, estimate, bound)
        was, self._problem = self._problem, problem
        if step is not None and before is not None and after is not None:
            text = clock_step_text(source, step, before, after)
            return ClockNews(f"{text}; {problem}" if problem else text, problem, step,
                             before, after)
        if problem and not was:
            return ClockNews(problem, problem)
        if was and not problem:
            return ClockNews("", "", ended=was)
        return None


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
