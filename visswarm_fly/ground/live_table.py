"""The ground station's live table on a terminal (`mission run` on a tty): the mission's
phase, time and step over every agent's row (`status_table.screen`), the last events under
it and, while it waits for an answer, the Ctrl-C question."""

from __future__ import annotations

from collections.abc import Sequence

from visswarm_fly.ground.station_state import StationState
from visswarm_fly.ground.status_table import screen
from visswarm_fly.ground.swarm_view import SwarmView
from visswarm_fly.mission.interpreter import MissionInterpreter
from visswarm_fly.mission.schema import Mission


class LiveTable:
    """Draws `mission`'s table on stdout when `on` (a terminal), at most every 0.5 s;
    `events` are the station's last event lines (shown as they are then)."""

    def __init__(
        self,
        on: bool,
        mission: Mission,
        view: SwarmView,
        state: StationState,
        interpreter: MissionInterpreter,
        events: Sequence[str],
    ) -> None:
        self.on = on
        self.mission = mission
        self.view = view
        self.state = state
        self.interpreter = interpreter
        self.events = events
        self._last = 0.0

    def show(self, force: bool = False) -> None:
        """Redraw the live table (a terminal only; at most every 0.5 s unless `force`)."""
        state = self.state
        now = state.clock.monotonic()
        if not self.on or (now - self._last < 0.5 and not force):
            return
        self._last = now
        title = (
            f"visswarm-fly mission run {self.mission.name}   phase {state.phase}"
            f"   t {state.mission_time():6.1f} s   step {self.interpreter.next_index}/"
            f"{len(self.mission.steps)}" + ("   PAUSED" if state.paused else "")
        )
        table = screen(title, self.view, now)
        question = f"\n\n{state.question} " if state.question else ""
        text = "\x1b[H\x1b[2J" + table + "\n\n" + "\n".join(self.events) + question
        print(text, end="" if question else "\n", flush=True)


__all__ = ["LiveTable"]
