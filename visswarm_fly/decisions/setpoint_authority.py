"""Who commands the vehicle: a pure value of the setpoint stream's holder and the offboard
flight, with its transitions.

Two things are tracked together because every question about "who flies the vehicle"
needs both:

- the setpoint stream's holder (`StreamHolder`): nobody (the autopilot acts on its own),
  the control loop, or the watchdog (it took the stream from a stalled loop to brake);
- the offboard flight: whether the control loop commands the vehicle in offboard (go-to
  or swarm) and whether the autopilot has reported OFFBOARD since the loop asked for it;
  and the watchdog's report of a trip (how long the loop had been silent, s) until the
  control loop has handled it.

Each transition returns a new value; the agent keeps the current one in one thread-safe
holder (`agent.vehicle_authority.VehicleAuthority`). The lifecycle's own view (it means to
command in GOTO and SWARM, before the loop has taken the stream) is `lifecycle_commands`.
No I/O and no clocks.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import StrEnum

from visswarm_fly.decisions import lifecycle as lc

COMMANDING_STATES = frozenset({lc.State.GOTO, lc.State.SWARM})


class StreamHolder(StrEnum):
    """Who may send setpoints to the autopilot."""

    NOBODY = "none"  # the autopilot acts on its own (hold, land, its failsafe)
    LOOP = "loop"  # the control loop's go-to or swarm setpoints
    WATCHDOG = "watchdog"  # the watchdog's brake, from its own thread


def lifecycle_commands(state: lc.State) -> bool:
    """The lifecycle means to command the vehicle in `state` (go-to or swarm), whether or
    not the control loop has taken the setpoint stream yet."""
    return state in COMMANDING_STATES


@dataclass(frozen=True)
class SetpointAuthority:
    """The setpoint stream's holder, the offboard flight and the watchdog's pending trip."""

    holder: StreamHolder = StreamHolder.NOBODY
    commanding: bool = False  # the control loop commands offboard (go-to or swarm)
    offboard_confirmed: bool = False  # the autopilot reported OFFBOARD since we asked
    watchdog_stall: float | None = None  # s the loop was silent at a trip not yet handled

    # ------------------------------------------------------------------ transitions

    def loop_takes_stream(self) -> SetpointAuthority:
        """The control loop holds the stream, before it enters offboard: the first
        setpoints (PX4 wants a stream before the switch) are the loop's to send."""
        return dataclasses.replace(self, holder=StreamHolder.LOOP)

    def loop_commands(self) -> SetpointAuthority:
        """The control loop commands the vehicle (its first setpoint has gone out)."""
        return dataclasses.replace(self, commanding=True)

    def offboard_requested(self) -> SetpointAuthority:
        """The loop asks the autopilot to switch to OFFBOARD: not confirmed until the
        autopilot reports it."""
        return dataclasses.replace(self, offboard_confirmed=False)

    def offboard_reported(self) -> SetpointAuthority:
        """The autopilot reported OFFBOARD while the loop commands: from now on any other
        mode means the autopilot or a pilot took over."""
        return dataclasses.replace(self, offboard_confirmed=True)

    def loop_stops(self) -> SetpointAuthority:
        """The control loop stops commanding (swarm off, hold, land, go-to, stop, landed,
        a watchdog trip); the stream's holder is released separately."""
        return dataclasses.replace(self, commanding=False, offboard_confirmed=False)

    def watchdog_takes_stream(self) -> SetpointAuthority:
        """The watchdog holds the stream to brake a stalled loop: a resumed loop's
        setpoints are refused from now on."""
        return dataclasses.replace(self, holder=StreamHolder.WATCHDOG)

    def watchdog_reports(self, stalled: float) -> SetpointAuthority:
        """The watchdog braked and held after the loop was silent `stalled` s."""
        return dataclasses.replace(self, watchdog_stall=stalled)

    def trip_handled(self) -> SetpointAuthority:
        """The control loop has seen the watchdog's trip report."""
        return dataclasses.replace(self, watchdog_stall=None)

    def released(self) -> SetpointAuthority:
        """Nobody sends setpoints: the vehicle is the autopilot's (failsafe, hold, land,
        return, take-off, stop, shutdown)."""
        return dataclasses.replace(self, holder=StreamHolder.NOBODY)

    # ------------------------------------------------------------------ questions

    @property
    def loop_may_send(self) -> bool:
        """A setpoint of the control loop may go out now."""
        return self.holder is StreamHolder.LOOP

    @property
    def stream_held(self) -> bool:
        """Someone (loop or watchdog) holds the stream: its last setpoint is re-sent."""
        return self.holder is not StreamHolder.NOBODY

    @property
    def watchdog_took_over(self) -> bool:
        """The watchdog took the stream, or reported a trip the loop has not handled."""
        return self.watchdog_stall is not None or self.holder is StreamHolder.WATCHDOG

    def swarming(self, state: lc.State) -> bool:
        """The control loop commands the swarm controller's accelerations in `state`."""
        return self.commanding and state is lc.State.SWARM
