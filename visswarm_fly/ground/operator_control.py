"""The operator's say in a running flight at the ground station.

Ctrl-C on a terminal (`interrupt()`) pauses the steps and asks whether to land or hold.
Landing on an interrupt (the answer "land", the next Ctrl-C, SIGTERM, or the first Ctrl-C
off a terminal) commands land and has the station watch the landing for `stop_grace` s
before it leaves (`stop`); a Ctrl-C while it is leaving (or while it asks) leaves at once
(`plan.interrupt_reaction` decides). A `land` or `abort` for all from another process
(a one-shot `mission land`, another ground station) ends the mission too.
"""

from __future__ import annotations

from collections.abc import Callable

from visswarm_fly.fadar.messages import Command
from visswarm_fly.ground import plan
from visswarm_fly.ground.station_state import StationOptions, StationState

QUESTION = "Ctrl-C: [l]and everyone or [h]old? (letter, Enter; Ctrl-C again lands)"


class OperatorControl:
    """Interrupts, the answer to the Ctrl-C question and other processes' land or abort,
    carried out on `state` with the station's `land_all` and `hold_all`; `show(force)`
    redraws the live table."""

    def __init__(
        self,
        state: StationState,
        options: StationOptions,
        land_all: Callable[[], None],
        hold_all: Callable[[], None],
        show: Callable[[bool], None],
        say: Callable[[str], None],
    ) -> None:
        self.state = state
        self.options = options
        self._land_all = land_all
        self._hold_all = hold_all
        self._show = show
        self._say = say
        self._interrupts = 0

    def interrupt(self, ask: Callable[[], None] | None) -> None:
        """Ctrl-C / SIGTERM (`ask`: how to ask the pilot, None off a terminal and for
        SIGTERM); `plan.interrupt_reaction` decides."""
        state = self.state
        self._interrupts += 1
        reaction = plan.interrupt_reaction(
            can_ask=ask is not None,
            first=self._interrupts == 1,
            asking=state.question is not None,
            leaving=state.stop_at is not None,
        )
        if reaction == "leave now":
            state.hurry = True
            self._say("interrupted again: leaving at once")
        elif reaction == "ask" and ask is not None:
            state.paused = True
            state.question = QUESTION
            self._show(True)
            ask()
        else:
            state.question = None
            self.stop(hurry=reaction == "land now")

    def stop(self, hurry: bool = False) -> None:
        """Land everyone (if anyone took off) and leave within `stop_grace` s."""
        state = self.state
        state.interrupted = True
        state.ending = "interrupted (Ctrl-C or SIGTERM)"
        state.stop_at = state.clock.monotonic()
        state.hurry = hurry
        if state.took_off:
            self._say(f"interrupted: landing everyone, leaving within "
                      f"{self.options.stop_grace:g} s (Ctrl-C again: at once)")
            self._land_all()
        else:
            state.landing = True
            self._say("interrupted: nobody took off, leaving")

    def answer(self, text: str) -> None:
        """The pilot's answer to the Ctrl-C question: 'h' holds, anything else lands."""
        if self.state.question is None:
            return  # a second Ctrl-C already decided
        self.state.question = None
        if text.strip().lower().startswith("h"):
            self._hold_all()
        else:
            self.stop()

    def on_command(self, command: Command, own: bool) -> None:
        """A command that reached the swarm: a land or abort for all from another process
        ends the mission (everyone lands)."""
        state = self.state
        ends = command.kind in ("land", "abort") and command.target == "all"
        if ends and not own and not state.landing:
            state.ending = f"{command.kind} for all from {command.sender}: the mission ends"
            self._say(state.ending)
            state.landing = True
            state.paused = True


__all__ = ["OperatorControl"]
