"""The one holder of who commands the vehicle: `decisions.setpoint_authority`'s value
behind a lock.

The autopilot port owns it (`AutopilotPort.authority`) and sends every setpoint through
it; the effect runner, the lifecycle events and the control loop read and change it here.
The watchdog takes the stream from its own thread (`brake_for_watchdog`) while the event
loop may be stalled, so the value only changes under the lock, and a setpoint is checked
and sent under the same lock: once the watchdog holds the stream, no setpoint of the loop
goes out after its brake. The lock is held while a setpoint is handed to the autopilot link
(a quick, non-blocking call), never across a call that waits for an answer.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from visswarm_fly.decisions.setpoint_authority import SetpointAuthority, StreamHolder


class VehicleAuthority:
    """Thread-safe: the current `SetpointAuthority` and the loop's setpoints counted
    (`setpoints_sent`, `setpoints_refused`: not the loop's stream when it tried)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value = SetpointAuthority()
        self.setpoints_sent = 0
        self.setpoints_refused = 0

    @property
    def current(self) -> SetpointAuthority:
        with self._lock:
            return self._value

    @property
    def holder(self) -> StreamHolder:
        """Who may send setpoints now."""
        return self.current.holder

    @property
    def commanding(self) -> bool:
        """The control loop commands offboard (go-to or swarm)."""
        return self.current.commanding

    @property
    def offboard_confirmed(self) -> bool:
        """The autopilot reported OFFBOARD since the loop asked for it."""
        return self.current.offboard_confirmed

    def _change(self, transition: Callable[[SetpointAuthority], SetpointAuthority]) -> None:
        with self._lock:
            self._value = transition(self._value)

    # ------------------------------------------------------------------ the stream

    def loop_takes_stream(self) -> None:
        """The control loop holds the stream from now on (before entering offboard)."""
        self._change(SetpointAuthority.loop_takes_stream)

    def release(self) -> None:
        """Nobody sends setpoints (failsafe, hold, land: let the autopilot act)."""
        self._change(SetpointAuthority.released)

    def send_for_loop(self, send: Callable[[], None]) -> bool:
        """`send()` a setpoint of the control loop if the loop holds the stream, checked and
        sent under one lock; False (and counted as refused) if it does not."""
        with self._lock:
            if not self._value.loop_may_send:
                self.setpoints_refused += 1
                return False
            send()
            self.setpoints_sent += 1
        return True

    def brake_for_watchdog(self, send: Callable[[], None]) -> None:
        """The watchdog takes the stream and `send()`s its brake setpoint, under one lock
        (any thread)."""
        with self._lock:
            self._value = self._value.watchdog_takes_stream()
            send()

    # ------------------------------------------------------------------ the offboard flight

    def loop_commands(self) -> None:
        self._change(SetpointAuthority.loop_commands)

    def offboard_requested(self) -> None:
        self._change(SetpointAuthority.offboard_requested)

    def offboard_reported(self) -> None:
        self._change(SetpointAuthority.offboard_reported)

    def loop_stops(self) -> None:
        self._change(SetpointAuthority.loop_stops)

    # ------------------------------------------------------------------ the watchdog's trip

    def watchdog_reports(self, stalled: float) -> None:
        """The watchdog braked and held after `stalled` s of silence (its thread)."""
        self._change(lambda value: value.watchdog_reports(stalled))

    def take_trip(self) -> float | None:
        """The watchdog's pending trip report (s the loop was silent), now handled; None if
        there was none."""
        with self._lock:
            stalled = self._value.watchdog_stall
            self._value = self._value.trip_handled()
        return stalled
