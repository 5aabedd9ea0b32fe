"""The control-loop watchdog: a thread outside the event loop that brakes a stalled agent.

MAVSDK re-sends the last offboard setpoint at 20 Hz from its own thread, so an event loop
that stalls (a blocking call, a GC pause, a hung callback) would leave the vehicle
accelerating on its last command. The loop calls `tick()` every iteration; if no tick
comes for `stall_timeout` s while the watchdog is armed, this thread (which needs nothing
from the event loop) calls `brake()` at 20 Hz for `brake_time` s — a zero-velocity
setpoint, which replaces the acceleration MAVSDK keeps re-sending — and then `hold()`,
and reports through `on_trip(stalled_for)`. It then stays disarmed until armed again.
What the loop's thread was running when the watchdog found it stalled is kept in
`last_stack` (its innermost frames, as text): the run log says where a loop stalled.

The callbacks run on the watchdog thread: they must be thread-safe and must not need the
event loop (the agent passes the vehicle's synchronous MAVSDK calls).
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections.abc import Callable

BRAKE_RESEND_PERIOD = 0.05  # s: 20 Hz, PX4 needs >= 2 Hz to stay in offboard
STACK_FRAMES = 12  # innermost frames of the stalled loop's thread kept in `last_stack`


class Watchdog:
    """Arm while offboard accelerations fly; tick every loop iteration; stop at shutdown."""

    def __init__(
        self,
        stall_timeout: float,
        brake_time: float,
        brake: Callable[[], None],
        hold: Callable[[], None],
        on_trip: Callable[[float], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.stall_timeout = stall_timeout
        self.brake_time = brake_time
        self._brake = brake
        self._hold = hold
        self._on_trip = on_trip
        self._clock = clock
        self._lock = threading.Lock()
        self._armed = False
        self._last_tick = clock()
        self._stop = threading.Event()
        self.trips = 0
        self.last_stall = 0.0  # s, how long the loop had been silent at the last trip
        self.last_stack = ""  # what the loop's thread was running at the last trip
        self._loop_thread: int | None = None  # the thread that ticks
        self.errors: list[str] = []
        self._thread = threading.Thread(target=self._run, name="agent-watchdog", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=self.brake_time + 2.0)

    def arm(self) -> None:
        """Start watching (offboard accelerations are flying); counts as a tick."""
        with self._lock:
            self._last_tick = self._clock()
            self._armed = True

    def disarm(self) -> None:
        with self._lock:
            self._armed = False

    @property
    def armed(self) -> bool:
        with self._lock:
            return self._armed

    def tick(self) -> None:
        """The control loop is alive (called once per iteration, from the event loop)."""
        with self._lock:
            self._last_tick = self._clock()
            self._loop_thread = threading.get_ident()

    def _poll_period(self) -> float:
        return max(0.005, min(0.05, self.stall_timeout / 4.0))

    def check(self) -> float | None:
        """One look: how long the loop has been silent if that trips the watchdog (it is
        then disarmed), else None."""
        with self._lock:
            stalled_for = self._clock() - self._last_tick
            trip = self._armed and stalled_for > self.stall_timeout
            if trip:
                self._armed = False
        return stalled_for if trip else None

    def _run(self) -> None:
        while not self._stop.wait(self._poll_period()):
            stalled_for = self.check()
            if stalled_for is not None:
                self._trip(stalled_for)

    def _call(self, action: Callable[[], None]) -> None:
        try:
            action()
        except Exception as error:  # the vehicle may be gone: note it, keep braking/holding
            self.errors.append(f"{type(error).__name__}: {error}")

    def _trip(self, stalled_for: float) -> None:
        self.trips += 1
        self.last_stall = stalled_for
        self.last_stack = self._loop_stack()
        end = self._clock() + self.brake_time
        while self._clock() < end and not self._stop.is_set():
            self._call(self._brake)
            self._stop.wait(BRAKE_RESEND_PERIOD)
        self._tripped(stalled_for)

    def _loop_stack(self) -> str:
        """The innermost frames the loop's thread is in now ("" if unknown)."""
        frame = sys._current_frames().get(self._loop_thread or -1)
        if frame is None:
            return ""
        return "".join(traceback.format_stack(frame)[-STACK_FRAMES:])

    def _tripped(self, stalled_for: float) -> None:
        """After the braking: hold, and report."""
        self._call(self._hold)
        if self._on_trip is not None:
            self._call(lambda: self._on_trip(stalled_for) if self._on_trip else None)
