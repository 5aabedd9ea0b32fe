"""What the parts of the ground station (`ground.station.MissionStation`) share: its
options, where the flight stands (`StationState`), how a phase waits (`WaitFor`) and how
it fails (`PhaseFailed`)."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from visswarm_fly.timebase import Clock


class PhaseFailed(RuntimeError):
    """A phase ran out of time or an agent refused: the station lands everyone."""


@dataclass(frozen=True)
class StationOptions:
    out_dir: Path
    ready_timeout: float = 60.0  # s for every agent to be alive, idle, with the same settings
    takeoff_timeout: float = 40.0
    start_timeout: float = 60.0
    start_tolerance: float = 1.0  # m from the start position
    start_speed: float = 0.5  # m/s, below this an agent counts as arrived
    swarm_on_timeout: float = 10.0
    land_timeout: float = 90.0
    tick_hz: float = 10.0  # step triggers and metrics rows
    table: bool = False  # draw the live table (a terminal)
    status_max_age: float = 2.0  # s, an older status counts as missing
    stop_grace: float = 3.0  # s to watch the landing after an interrupt before leaving
    nobody_hint: str = "no agent was seen"  # the line when no agent was ever seen
    source: str = "flight"  # summary.json `source`: "flight", or "rehearsal"


@dataclass
class StationState:
    """Where the flight stands, read and set by every part of the station: its phase, the
    mission clock (`t0` on `clock`'s monotonic time) and the flags that pause, end or hurry
    it."""

    clock: Clock  # the machine's clocks (or a rehearsal's)
    phase: str = "starting"
    t0: float | None = None  # monotonic time of swarm on = mission time 0
    paused: bool = False  # no step fires
    landing: bool = False  # everyone lands: the steps are over
    took_off: bool = False  # a takeoff was sent: from now on everyone must land
    failed: bool = False  # a phase failed
    interrupted: bool = False  # Ctrl-C / SIGTERM landed everyone
    stop_at: float | None = None  # monotonic s of that interrupt
    hurry: bool = False  # leave at once (a further Ctrl-C)
    question: str | None = None  # the Ctrl-C question while it waits for an answer
    ending: str = ""  # one line: why the flight ended the way it did (not completed)

    def mission_time(self) -> float:
        """Seconds since swarm on (0 before)."""
        return 0.0 if self.t0 is None else self.clock.monotonic() - self.t0

    def t(self) -> float | None:
        """Seconds since swarm on, None before (the flight record's `t`)."""
        return None if self.t0 is None else self.clock.monotonic() - self.t0

    def at(self) -> str:
        """'t   12.3 s  ' in the mission (the prefix of the record's lines), else ''."""
        t = self.t()
        return "" if t is None else f"t {t:6.1f} s  "


class WaitFor(Protocol):
    """`MissionStation.wait_for`: wait in phase `what` until `problems()` is empty, calling
    `every()` on each tick; PhaseFailed with the last problems after `timeout` s."""

    def __call__(
        self,
        what: str,
        problems: Callable[[], list[str]],
        timeout: float,
        every: Callable[[], None] | None = None,
    ) -> Awaitable[None]: ...


__all__ = ["PhaseFailed", "StationOptions", "StationState", "WaitFor"]
