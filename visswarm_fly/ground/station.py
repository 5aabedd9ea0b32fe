"""`mission run`: fly one mission with the agents on the network.

Phases, each with a timeout (a phase that fails lands everyone and ends with status 1):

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
6. wait until everyone has landed, close the run directory.

Throughout, a heartbeat goes to cmd/all at 2 Hz (the agents' ground-silence failsafe), and
every command that reaches the swarm (ours, another process's on cmd/*, an agent's own
failsafe) goes into the flight record (`ground.record`) with the agents' answers (a
refused request of the start or of a step also goes into the summary's `refused`); a
`land` or `abort` for all from another process ends the mission (everyone lands).

Ctrl-C on a terminal (`interrupt()`) pauses the steps and asks whether to land or hold.
Landing on an interrupt (the answer "land", the next Ctrl-C, SIGTERM, or the first Ctrl-C
off a terminal) commands land, watches the landing for `stop_grace` s, writes the run
directory and returns: the station leaves within 5 s even when vehicles cannot land (they
keep landing on the command; one that missed it holds and lands on the agents' own
ground-silence failsafe). A Ctrl-C while it is leaving (or while it asks) leaves at once.
Phases that fail before take-off land nobody and do not wait for agents never seen.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from visswarm_fly.core import metrics
from visswarm_fly.fadar.messages import Command, Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.ground import plan
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.record import FlightRecord, exit_status, outcome
from visswarm_fly.ground.status_table import screen
from visswarm_fly.ground.swarm_view import SwarmView
from visswarm_fly.mission.interpreter import MissionInterpreter, Order, Send
from visswarm_fly.mission.physical import point_refusal
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rundir.writer import RunWriter
from visswarm_fly.textsafe import printable

if TYPE_CHECKING:
    from visswarm_fly.ground.world_record import WorldRecord


def _warm_up_metrics() -> None:
    """Load the metrics' compiled kernels now, with everyone on the ground: done by the first
    metrics row after swarm on instead, it blocked the station's loop for ~8 s on a loaded
    2-core machine (0.7 s of CPU), long enough for the agents to hold on ground silence."""
    from visswarm_fly.rundir.writer import SAFETY_DISTANCE

    p = np.array([[0.0, 0.0, 10.0], [6.0, 0.0, 10.0]])
    metrics.metrics_and_close_pairs(p, np.zeros_like(p), SAFETY_DISTANCE, None)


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


class MissionStation:
    """Flies `mission` through `link`; `run()` returns the exit status (0: flown and landed)."""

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
        self.writer: RunWriter | None = None
        self.t0: float | None = None  # monotonic time of swarm on = mission time 0
        self.phase = "starting"
        self.paused = False
        self.landing = False
        self.took_off = False  # a takeoff was sent: from now on everyone must land
        self.failed = False  # a phase failed
        self.interrupted = False  # Ctrl-C / SIGTERM landed everyone
        self.stop_at: float | None = None  # monotonic s of that interrupt
        self.hurry = False  # leave at once (a further Ctrl-C)
        self.outcome = "completed"
        self.record = FlightRecord()
        self.preflight_dropped: dict[str, dict[str, int]] = {}
        self.interpreter = MissionInterpreter(mission)
        self.orders: dict[int, Order] = {}  # seq of a command we sent -> the order it carried
        # the requests of steps this station refused itself (a target it must not send):
        # summary.json `refused` entries, as the agents' own refusals
        self.ground_refused: list[dict[str, Any]] = []
        self._interrupts = 0
        self.question: str | None = None  # the Ctrl-C question while it waits for an answer
        self._last_table = 0.0
        self.summary: dict[str, Any] = {}
        self.ending = ""  # one line: why the flight ended the way it did (not completed)
        self.world: WorldRecord | None = None  # a mission `world`: its record (ground.world_record)
        if mission.world is not None:
            from visswarm_fly.ground.world_record import WorldRecord

            self.world = WorldRecord(mission.world, self.ids, mission.swarm.radius)
        link.pose_listeners.append(self._record)
        link.status_listeners.append(self._on_status)
        link.command_listeners.append(self._on_command)

    def say(self, text: str) -> None:
        text = printable(text)  # an agent's text in it: no control sequence (textsafe)
        self.events.append(f"{time.strftime('%H:%M:%S', time.localtime(self.clock.time()))} {text}")
        self._say(text)

    # ------------------------------------------------------------------ facts

    def statuses(self) -> dict[int, Status | None]:
        return self.view.statuses()

    def airborne(self) -> set[int]:
        return self.view.airborne()

    def mission_time(self) -> float:
        return 0.0 if self.t0 is None else self.clock.monotonic() - self.t0

    def _t(self) -> float | None:
        return None if self.t0 is None else self.clock.monotonic() - self.t0

    # ------------------------------------------------------------------ the record

    def _on_command(self, command: Command, own: bool) -> None:
        entry = self.record.command(command, own, self._t(), self.phase)
        if entry is None:
            return
        fields = "".join(f" {k}={v}" for k, v in entry.fields.items() if k != "mission_hash")
        origin = "" if own else " (another process)"
        self.say(f"{self._at()}command {command.kind}{fields} to {command.target} from "
                 f"{command.sender}{origin}, seq {command.seq}")
        ends = command.kind in ("land", "abort") and command.target == "all"
        if ends and not own and not self.landing:
            self.ending = f"{command.kind} for all from {command.sender}: the mission ends"
            self.say(self.ending)
            self.landing = True
            self.paused = True

    def _on_status(self, status: Status) -> None:
        for line in self.record.status(status, self._t(), self.phase):
            self.say(self._at() + line)
        if self.world is not None:
            for line in self.world.status(status, recording=self.writer is not None):
                self.say(self._at() + line)

    def _at(self) -> str:
        """'t   12.3 s  ' in the mission (the prefix of the record's lines), else ''."""
        t = self._t()
        return "" if t is None else f"t {t:6.1f} s  "

    # ------------------------------------------------------------------ recording

    def _record(self, pose: Neighbour) -> None:
        if self.writer is not None and self.t0 is not None:
            t = pose.received - self.t0
            self.writer.add_trajectory(t, [pose.id], [pose.position], [pose.velocity])
        if pose.id not in self.record.compromised and (
            self.link.poses.speakers.compromised_since(pose.id, pose.received) is not None
        ):  # its key in use twice, heard here
            lines = self.record.key_in_use_twice((pose.id,), "ground", self._t(), pose.stamp,
                                                 self.phase)
            for line in lines:
                self.say(self._at() + line)

    def _sample_metrics(self) -> None:
        """One metrics row of the swarm at one instant (`plan.at_one_instant`)."""
        poses, wall = self.view.drawn_poses(), self.clock.time()
        world = None
        if self.world is not None and self.writer is not None:  # the world's columns
            world = self.world.measure(self.view.flying_poses(), wall, self.statuses())
        if self.writer is not None and poses:
            self.writer.add_metrics(
                self.mission_time(),
                plan.at_one_instant(poses, wall),
                [p.velocity for p in poses],
                ids=[p.id for p in poses],
                world=world,
            )

    # ------------------------------------------------------------------ display

    def show(self, force: bool = False) -> None:
        """Redraw the live table (a terminal only; at most every 0.5 s unless `force`)."""
        now = self.clock.monotonic()
        if not self.options.table or (now - self._last_table < 0.5 and not force):
            return
        self._last_table = now
        title = (
            f"visswarm-fly mission run {self.mission.name}   phase {self.phase}"
            f"   t {self.mission_time():6.1f} s   step {self.interpreter.next_index}/"
            f"{len(self.mission.steps)}" + ("   PAUSED" if self.paused else "")
        )
        table = screen(title, self.view, now)
        question = f"\n\n{self.question} " if self.question else ""
        text = "\x1b[H\x1b[2J" + table + "\n\n" + "\n".join(self.events) + question
        print(text, end="" if question else "\n", flush=True)

    # ------------------------------------------------------------------ waiting

    async def wait_for(
        self,
        what: str,
        problems: Callable[[], list[str]],
        timeout: float,
        every: Callable[[], None] | None = None,
    ) -> None:
        """Wait until `problems()` is empty; PhaseFailed with the last problems on timeout."""
        self.phase = what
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
        o = self.options
        _warm_up_metrics()
        if self.world is not None:
            self.world.warm_up()
        try:
            await self._prepare()
            disagree = [
                f"agent {i}: settings {s.settings_hash} != mission {self.mission.settings_hash(i)}"
                for i, s in self.statuses().items()
                if s is not None and s.settings_hash != self.mission.settings_hash(i)
            ]
            if disagree:  # never switch on a swarm whose agents fly different settings
                raise PhaseFailed("agents disagree on the settings: " + "; ".join(disagree))
            self.say("swarm on")
            start = self.interpreter.start()
            for send in start.sends:
                self._send(start, send)
            await self.wait_for(
                "switching the swarm on",
                lambda: plan.state_problems(self.ids, self.statuses(), frozenset({"swarm"})),
                o.swarm_on_timeout,
            )
            self.t0 = self.clock.monotonic()
            self.writer = RunWriter(o.out_dir, self.mission.name, self.ids,
                                    world=self.world is not None)
            await self._fly_steps()
        except PhaseFailed as error:
            self.failed = not self.landing  # else an interrupt or an operator's land
            if self.failed:
                self.ending = str(error)
            if not self.took_off:
                self.say(f"{error}: nobody took off")
                if self.failed and not self.view.seen():
                    self.ending = self.options.nobody_hint
                    self.say(self.ending)
            elif not self.landing:
                self.say(f"{error}: landing everyone")
        if self.took_off and not self.landing:
            self.land_all()
        return await self._finish()

    async def _prepare(self) -> None:
        o = self.options
        last_hand_out = [0.0]

        def hand_out() -> None:
            if self.clock.monotonic() - last_hand_out[0] >= 1.0:
                self.link.hand_out_mission(self.text)
                last_hand_out[0] = self.clock.monotonic()

        await self.wait_for(
            "waiting for the agents",
            lambda: plan.readiness_problems(self.mission, self.link.alive, self.statuses()),
            o.ready_timeout,
            every=hand_out,
        )
        self._note_preflight_drops()
        self.took_off = True
        self.link.send_to("takeoff", self.ids, altitude=self.mission.flight.takeoff_altitude)
        await self.wait_for(
            "taking off",
            self._failing_or(frozenset({"hold"})),
            o.takeoff_timeout,
        )
        for agent_id, start in zip(self.ids, self.mission.swarm.start_positions, strict=True):
            self.link.send("goto", agent_id, position=tuple(start))
        await self.wait_for(
            "flying to the start positions",
            lambda: plan.start_problems(
                self.mission,
                {i: self.link.poses.latest(i) for i in self.ids},
                o.start_tolerance,
                o.start_speed,
            ),
            o.start_timeout,
        )

    def _note_preflight_drops(self) -> None:
        """Every agent's drop counters when all are ready: all 0 on a healthy network."""
        self.preflight_dropped = {
            str(i): dict(s.dropped) for i, s in self.statuses().items() if s is not None
        }
        nonzero = {i: d for i, d in self.preflight_dropped.items() if any(d.values())}
        if nonzero:
            self.say(f"pre-flight drop counters not 0: {nonzero}")

    def _failing_or(self, wanted: frozenset[str]) -> Callable[[], list[str]]:
        """Problems until every agent is in `wanted`; an agent back on the ground fails at once."""

        def problems() -> list[str]:
            statuses = self.statuses()
            for agent_id, status in statuses.items():
                if status is not None and status.state == "idle" and status.last_error:
                    raise PhaseFailed(f"agent {agent_id} stayed on the ground: {status.last_error}")
            return plan.state_problems(self.ids, statuses, wanted)

        return problems

    async def _fly_steps(self) -> None:
        self.phase = "mission"
        period = 1.0 / self.options.tick_hz
        while not self.landing:
            t = self.mission_time()
            self._sample_metrics()
            if not self.paused:
                com, speed = plan.swarm_state(self.view.drawn_poses())
                states = {i: s.state if s else None for i, s in self.statuses().items()}
                for order in self.interpreter.due(t, com, speed, states):
                    self._fire(order)
                if self.interpreter.finished and t >= self.mission.sim.duration:
                    self.say(f"mission time {t:.0f} s is over: landing everyone")
                    self.land_all()
                if self.view.everyone_down():
                    self.landing = True
            self.show()
            await asyncio.sleep(period)

    def _fire(self, order: Order) -> None:
        step, t = order.step, order.time
        assert step is not None
        self.say(f"t {t:6.1f} s  step {step.index} ({order.how}): {order.name}")
        if self.writer is not None:
            self.writer.mark_step(t, step.index, order.how, step.name, action=step.action)
        for send in order.sends:
            self._send(order, send)

    def _send(self, order: Order, send: Send) -> None:
        agents = send.agents
        point = send.fields.get("position")
        if point is not None:  # no agent is sent where it must not fly (it would refuse too)
            refusals = {a: point_refusal(self.mission, send.kind, point, a) for a in agents}
            for agent, reason in refusals.items():
                if reason:
                    self.say(f"agent {agent}: {reason} (not sent)")
                    entry = {"t": round(order.time, 4), "step": order.index, "name": order.name,
                             "agent": agent, "kind": send.kind, "reason": reason}
                    self.ground_refused.append(entry)
            agents = tuple(a for a in agents if not refusals[a])
            if not agents:
                return
        # timed (all agents act at the same instant) and retried until answered
        for command in self.link.send_step(send.kind, agents, **send.fields):
            self.orders[command.seq] = order  # its refusals go into the summary's `refused`

    def land_all(self) -> None:
        self.landing = True
        self.paused = True
        self.link.send_to("land", self.ids)

    def hold_all(self) -> None:
        self.paused = True
        self.link.send_to("hold", self.ids)
        self.say("everyone holds: Ctrl-C again to land")

    async def _finish(self) -> int:
        landed = not self.took_off  # nobody took off: nobody to land
        if self.took_off and not self.hurry:
            timeout = self.options.land_timeout
            if self.stop_at is not None:  # interrupted: watch the landing a moment, then leave
                timeout = max(0.0, self.stop_at + self.options.stop_grace - self.clock.monotonic())
            try:
                await self.wait_for(
                    "landing", self.view.landing_problems, timeout, self._sample_metrics
                )
                landed = True
            except PhaseFailed as error:
                self.say(str(error))
        if self.took_off and not landed and self.stop_at is not None:
            f = self.mission.flight
            self.say(
                "leaving while agents land: land was commanded; an agent that missed it "
                f"holds after {f.ground_hold_after:g} s and lands after "
                f"{f.ground_land_after:g} s of ground-station silence"
            )
        self.show(force=True)
        self.outcome = outcome(self.record, self.failed, self.interrupted)
        code = exit_status(self.outcome, landed)
        self.say(f"outcome: {self.outcome} (exit status {code})")
        self.link.stop_input()  # no callback may reach the writer once it is closed
        self.summary = self._close_run_directory(landed, code)
        return code

    def _close_run_directory(self, landed: bool, code: int) -> dict[str, Any]:
        statuses = self.statuses()
        extra = {
            "source": self.options.source,
            "radius": self.mission.swarm.radius,  # m, the spheres `visswarm-fly view` draws
            "outcome": self.outcome,
            "exit_status": code,
            "landed": landed,
            "disarmed": all(s is not None and not s.armed for s in statuses.values()),
            "interrupted": self.interrupted,
            "commands": self.record.as_json(),
            "refused": sorted(
                self.record.refusals(
                    {seq: (o.index, o.name, o.time) for seq, o in self.orders.items()}
                ) + self.ground_refused, key=lambda r: (r["t"], r["step"] is not None, r["agent"]),
            ),
            "commands_left_out": self.record.left_out,
            "preflight_dropped": self.preflight_dropped,
            "ground_dropped": dict(self.link.poses.dropped + self.link.dropped),
            "agent_errors": {
                str(i): s.last_error for i, s in statuses.items() if s is not None and s.last_error
            },
            "never_acknowledged": self.link.retry.never_acknowledged,
            "command_retries": self.link.retry.retries,
            "late_commands": {
                str(i): s.late_commands for i, s in statuses.items() if s and s.late_commands
            },
            "agents_dropped": {
                str(i): dict(s.dropped) for i, s in statuses.items() if s is not None
            },
        }
        if self.world is not None:
            extra.update(self.world.summary())
        writer = self.writer or RunWriter(self.options.out_dir, self.mission.name, self.ids,
                                          world=self.world is not None)
        return writer.close(extra, plots=not self.hurry)

    # ------------------------------------------------------------------ interrupts

    def interrupt(self, ask: Callable[[], None] | None) -> None:
        """Ctrl-C / SIGTERM (`ask`: how to ask the pilot, None off a terminal and for
        SIGTERM); `plan.interrupt_reaction` decides."""
        self._interrupts += 1
        reaction = plan.interrupt_reaction(
            can_ask=ask is not None,
            first=self._interrupts == 1,
            asking=self.question is not None,
            leaving=self.stop_at is not None,
        )
        if reaction == "leave now":
            self.hurry = True
            self.say("interrupted again: leaving at once")
        elif reaction == "ask" and ask is not None:
            self.paused = True
            self.question = "Ctrl-C: [l]and everyone or [h]old? (letter, Enter; Ctrl-C again lands)"
            self.show(force=True)
            ask()
        else:
            self.question = None
            self.stop(hurry=reaction == "land now")

    def stop(self, hurry: bool = False) -> None:
        """Land everyone (if anyone took off) and leave within `stop_grace` s."""
        self.interrupted = True
        self.ending = "interrupted (Ctrl-C or SIGTERM)"
        self.stop_at = self.clock.monotonic()
        self.hurry = hurry
        if self.took_off:
            self.say(f"interrupted: landing everyone, leaving within {self.options.stop_grace:g} s"
                     " (Ctrl-C again: at once)")
            self.land_all()
        else:
            self.landing = True
            self.say("interrupted: nobody took off, leaving")

    def answer(self, text: str) -> None:
        """The pilot's answer to the Ctrl-C question: 'h' holds, anything else lands."""
        if self.question is None:
            return  # a second Ctrl-C already decided
        self.question = None
        if text.strip().lower().startswith("h"):
            self.hold_all()
        else:
            self.stop()
