"""`mission run`: fly one mission with the agents on the network.

Phases, each with a timeout (a phase that fails lands everyone and ends with status 1),
1-3 `ground.preflight`'s, 4-5 `ground.step_firing`'s:

1. hand out the mission (mission key, every second) until every agent is alive, reports
   a fresh status, stands idle and flies with the mission's `settings_hash`;
2. take off to `flight.takeoff_altitude`, wait until everyone holds in the air;
3. send each agent to its `swarm.start` position and wait until all are there;
4. send the mission start the interpreter says (swarm on for every agent; mission time 0:
   recording into the run directory starts);
5. fire the mission steps with the mission interpreter (`mission.interpreter`, the
   simulator's own), fed with the centre of mass and swarm speed of the poses of the
   agents drawn in the observation (hold, goto, swarm, failsafe) and the agents' states;
   after the last step, wait until `sim.duration` and land everyone;
6. wait until everyone has landed, close the run directory (`ground.station_recording`).

Throughout, a heartbeat goes to cmd/all at 2 Hz (the agents' ground-silence failsafe), and
every command that reaches the swarm (ours, another process's on cmd/*, an agent's own
failsafe) goes into the flight record (`ground.record`) with the agents' answers (a
refused request of the start or of a step also goes into the summary's `refused`); a
`land` or `abort` for all from another process ends the mission (everyone lands).

Ctrl-C on a terminal (`interrupt()`, `ground.operator_control`) pauses the steps and asks
whether to land or hold. Landing on an interrupt (the answer "land", the next Ctrl-C,
SIGTERM, or the first Ctrl-C off a terminal) commands land, watches the landing for
`stop_grace` s, writes the run directory and returns: the station leaves within 5 s even
when vehicles cannot land (they keep landing on the command; one that missed it holds and
lands on the agents' own ground-silence failsafe). A Ctrl-C while it is leaving (or while
it asks) leaves at once.
Phases that fail before take-off land nobody and do not wait for agents never seen.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING

from visswarm_fly.fadar.messages import Command
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.live_table import LiveTable
from visswarm_fly.ground.operator_control import OperatorControl
from visswarm_fly.ground.preflight import Preflight
from visswarm_fly.ground.record import FlightRecord, exit_status, outcome
from visswarm_fly.ground.station_recording import StationRecording
from visswarm_fly.ground.station_state import PhaseFailed, StationOptions, StationState
from visswarm_fly.ground.step_firing import StepFiring
from visswarm_fly.ground.swarm_view import SwarmView
from visswarm_fly.mission.interpreter import MissionInterpreter
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Hold, Land
from visswarm_fly.rundir.writer import RunWriter
from visswarm_fly.textsafe import printable

if TYPE_CHECKING:
    from visswarm_fly.ground.world_record import WorldRecord


class MissionStation:
    """Flies `mission` through `link`; `run()` returns the exit status (0: flown and landed).

    Its parts, each with the flight's `state` (`StationState`) in hand: `preflight` (the
    phases up to the start positions), `steps` (swarm on and the mission's steps),
    `recording` (the flight record and the run directory), `operator` (interrupts, the
    Ctrl-C question, another process's land), `table` (a terminal's live table); the
    station runs the phases, waits in them, lands or holds everyone, keeps the events."""

    def __init__(
        self,
        mission: Mission,
        mission_text: str,
        link: GroundLink,
        options: StationOptions,
        say: Callable[[str], None],
    ) -> None:
        self.clock = link.clock  # the machine's clocks (or a rehearsal's)
        self.mission = mission
        self.text = mission_text
        self.link = link
        self.options = options
        self._say = say
        self.events: deque[str] = deque(maxlen=8)  # the last events, under the live table
        self.ids = mission.agent_ids
        self.view = SwarmView(link, self.ids, options.status_max_age, link.clock)
        self.state = StationState(link.clock)
        self.outcome = "completed"
        self.summary: dict[str, object] = {}
        self.record = FlightRecord()
        self.world: WorldRecord | None = None  # a mission `world`: its record (ground.world_record)
        if mission.world is not None:
            from visswarm_fly.ground.world_record import WorldRecord

            self.world = WorldRecord(mission.world, self.ids, mission.swarm.radius)
        self.interpreter = MissionInterpreter(mission)
        self.table = LiveTable(options.table, mission, self.view, self.state, self.interpreter,
                               self.events)
        self.recording = StationRecording(mission, link, self.view, self.state, options,
                                          self.record, self.world, self.say)
        self.preflight = Preflight(mission, mission_text, link, self.view, self.state, options,
                                   self.wait_for, self.say)
        self.steps = StepFiring(mission, link, self.view, self.state, options, self.interpreter,
                                self.recording, self.wait_for, self.land_all, self.show,
                                self.say)
        self.operator = OperatorControl(self.state, options, self.land_all, self.hold_all,
                                        self.show, self.say)
        link.pose_listeners.append(self.recording.on_pose)
        link.status_listeners.append(self.recording.on_status)
        link.command_listeners.append(self._on_command)

    def say(self, text: str) -> None:
        text = printable(text)  # an agent's text in it: no control sequence (textsafe)
        self.events.append(f"{time.strftime('%H:%M:%S', time.localtime(self.clock.time()))} {text}")
        self._say(text)

    def _on_command(self, command: Command, own: bool) -> None:
        self.recording.on_command(command, own)
        self.operator.on_command(command, own)  # recorded or not (a full record): it ends

    # ------------------------------------------------------------------ the state
    # Where the flight stands is its `state`'s; these read (and set) it as the station's.

    def mission_time(self) -> float:
        return self.state.mission_time()

    @property
    def phase(self) -> str:
        return self.state.phase

    @property
    def t0(self) -> float | None:
        """Monotonic s of swarm on = mission time 0 (None before)."""
        return self.state.t0

    @t0.setter
    def t0(self, value: float | None) -> None:
        self.state.t0 = value

    @property
    def paused(self) -> bool:
        return self.state.paused

    @paused.setter
    def paused(self, value: bool) -> None:
        self.state.paused = value

    @property
    def landing(self) -> bool:
        return self.state.landing

    @landing.setter
    def landing(self, value: bool) -> None:
        self.state.landing = value

    @property
    def took_off(self) -> bool:
        return self.state.took_off

    @took_off.setter
    def took_off(self, value: bool) -> None:
        self.state.took_off = value

    @property
    def hurry(self) -> bool:
        return self.state.hurry

    @hurry.setter
    def hurry(self, value: bool) -> None:
        self.state.hurry = value

    @property
    def interrupted(self) -> bool:
        return self.state.interrupted

    @property
    def ending(self) -> str:
        """One line: why the flight ended the way it did (not completed)."""
        return self.state.ending

    @property
    def writer(self) -> RunWriter | None:
        """The run directory's writer, from swarm on (`recording`'s)."""
        return self.recording.writer

    @writer.setter
    def writer(self, value: RunWriter | None) -> None:
        self.recording.writer = value

    # ------------------------------------------------------------------ display

    def show(self, force: bool = False) -> None:
        """Redraw the live table (a terminal only; at most every 0.5 s unless `force`)."""
        self.table.show(force)

    # ------------------------------------------------------------------ waiting

    async def wait_for(
        self,
        what: str,
        problems: Callable[[], list[str]],
        timeout: float,
        every: Callable[[], None] | None = None,
    ) -> None:
        """Wait until `problems()` is empty; PhaseFailed with the last problems on timeout."""
        self.state.phase = what
        self.say(f"{what} ...")
        deadline = self.clock.monotonic() + timeout
        last: list[str] = []
        while True:
            if self.hurry:
                raise PhaseFailed(f"{what}: left at once")
            if self.landing and what != "landing":
                raise PhaseFailed("landing requested")
            last = problems()
            if not last:
                self.say(f"{what}: done")
                return
            if self.clock.monotonic() > deadline:
                raise PhaseFailed(f"{what}: timed out after {timeout:.0f} s: " + "; ".join(last))
            if every is not None:
                every()
            self.show()
            await asyncio.sleep(1.0 / self.options.tick_hz)

    # ------------------------------------------------------------------ phases

    async def run(self) -> int:
        state = self.state
        self.recording.warm_up()
        try:
            await self.preflight.run()
            await self.steps.switch_on()
            await self.steps.fly()
        except PhaseFailed as error:
            state.failed = not state.landing  # else an interrupt or an operator's land
            if state.failed:
                state.ending = str(error)
            if not state.took_off:
                self.say(f"{error}: nobody took off")
                if state.failed and not self.view.seen():
                    state.ending = self.options.nobody_hint
                    self.say(state.ending)
            elif not state.landing:
                self.say(f"{error}: landing everyone")
        if state.took_off and not state.landing:
            self.land_all()
        return await self._finish()

    def land_all(self) -> None:
        """Land everyone: the steps stop, the station waits for the landing."""
        self.state.landing = True
        self.state.paused = True
        self.link.send_to(Land(), self.ids)

    def hold_all(self) -> None:
        """Everyone holds where it is: the steps pause."""
        self.state.paused = True
        self.link.send_to(Hold(), self.ids)
        self.say("everyone holds: Ctrl-C again to land")

    async def _finish(self) -> int:
        """The landing watched (briefly after an interrupt); the outcome; the run directory
        closed (summary.json)."""
        state, o = self.state, self.options
        landed = not state.took_off  # nobody took off: nobody to land
        if state.took_off and not state.hurry:
            timeout = o.land_timeout
            if state.stop_at is not None:  # interrupted: watch the landing a moment, then leave
                timeout = max(0.0, state.stop_at + o.stop_grace - self.clock.monotonic())
            try:
                await self.wait_for(
                    "landing", self.view.landing_problems, timeout,
                    self.recording.sample_metrics,
                )
                landed = True
            except PhaseFailed as error:
                self.say(str(error))
        if state.took_off and not landed and state.stop_at is not None:
            f = self.mission.flight
            self.say(
                "leaving while agents land: land was commanded; an agent that missed it "
                f"holds after {f.ground_hold_after:g} s and lands after "
                f"{f.ground_land_after:g} s of ground-station silence"
            )
        self.show(force=True)
        self.outcome = outcome(self.record, state.failed, state.interrupted)
        code = exit_status(self.outcome, landed)
        self.say(f"outcome: {self.outcome} (exit status {code})")
        self.link.stop_input()  # no callback may reach the writer once it is closed
        self.summary = self.recording.close(landed, code, self.outcome,
                                            self.steps.refused(self.record),
                                            self.preflight.dropped)
        return code

    # ------------------------------------------------------------------ the operator

    def interrupt(self, ask: Callable[[], None] | None) -> None:
        """Ctrl-C / SIGTERM (`ask`: how to ask the pilot, None off a terminal and for
        SIGTERM): `operator` decides."""
        self.operator.interrupt(ask)

    def answer(self, text: str) -> None:
        """The pilot's answer to the Ctrl-C question: 'h' holds, anything else lands."""
        self.operator.answer(text)


__all__ = ["MissionStation", "PhaseFailed", "StationOptions"]
