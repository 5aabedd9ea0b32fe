"""The agent's 30 Hz control loop: commands -> lifecycle -> safety -> controller -> setpoint.

One `tick()` per period, on the event loop, in this order:
1. tell the watchdog we are alive;
2. commands that arrived (`CommandIntake`) -> `lifecycle` decision -> acknowledgement;
3. what the vehicle did (`autopilot_link`: link lost/back; `vehicle_events`: airborne,
   landed, offboard lost; the watchdog's trip) -> lifecycle events;
4. safety checks (`safety.airborne_verdict`: ground station silent, own position
   stale/invalid, geofence, the agent's own hard limits; another process with our id)
   -> lifecycle events;
5. in `swarm`: own state + drawn neighbours (and outsiders: `world_view`) -> `SwarmStep`
   (the core `SwarmController`) -> clamped NED acceleration setpoint; in `goto`: the
   position setpoint.
The decisions are the pure `lifecycle` and `safety`; `EffectRunner` carries out their
effects (the autopilot's part in its own task, so the loop never waits for an ACK);
`publishing` puts pose and status. A tick never raises: an autopilot error (a
`VehicleError`) or a bug is noted in `last_error` and the log, and the loop goes on.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from visswarm_fly.agent.autopilot_port import AutopilotPort
from visswarm_fly.agent.clock import ClockWatch, SwarmClock, clock_blocker
from visswarm_fly.agent.command_intake import CommandIntake
from visswarm_fly.agent.effects import EffectRunner
from visswarm_fly.agent.loop_timing import LoopTiming
from visswarm_fly.agent.mavsdk_calls import VehicleError
from visswarm_fly.agent.percentiles import StreamingPercentiles
from visswarm_fly.agent.publishing import PosePublisher, build_status, run_summary
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.agent.vehicle_events import VehicleEvent, vehicle_event
from visswarm_fly.agent.watchdog import Watchdog
from visswarm_fly.agent.world_view import world_view_of
from visswarm_fly.decisions import lifecycle as lc
from visswarm_fly.decisions.autopilot_link import AutopilotLink, LinkChange
from visswarm_fly.decisions.effects import VehicleEffect
from visswarm_fly.decisions.safety import (
    Reaction,
    airborne_verdict,
    resume_blocker,
    takeoff_blocker,
    takeoff_limit_blocker,
)
from visswarm_fly.fadar.compensation import BeyondHorizon, DrawnNeighbours, draw_neighbours
from visswarm_fly.fadar.exchange import CommandChannel, FadarExchange, StatusPublisher
from visswarm_fly.fadar.messages import Ack, Command, OutsiderSeen
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.fadar.speakers import key_in_use_text
from visswarm_fly.mission.interpreter import AIRBORNE_STATES
from visswarm_fly.mission.physical import DEFAULT_LIMITS, HardLimits, point_refusal
from visswarm_fly.mission.schema import FlightConfig, Mission
from visswarm_fly.security.revocations import RevocationFeed
from visswarm_fly.timebase import SYSTEM_CLOCK, Clock


class ControlLoop:
    """Everything the running agent does between start-up and shutdown."""

    def __init__(
        self,
        agent_id: int,
        mission: Mission,
        life: lc.Lifecycle,
        vehicle: AutopilotPort,
        table: NeighbourTable,
        exchange: FadarExchange,
        channel: CommandChannel,
        status: StatusPublisher,
        log: RunLog,
        control_hz: float,
        clock: SwarmClock | None = None,
        host: Clock = SYSTEM_CLOCK,
        *,
        limits: HardLimits = DEFAULT_LIMITS,
        revocations: RevocationFeed | None = None,
        mission_loader: Callable[[str, str], Mission] | None = None,
        mission_digest: str | None = None,
    ) -> None:
        self.host = host  # the machine's clocks (monotonic s for the loop's schedule)
        self.id = agent_id
        self.mission = mission
        self.life = life
        self.vehicle = vehicle
        self.table = table
        self.exchange = exchange
        self.channel = channel
        self.status = status
        self.log = log
        self.timing = LoopTiming(1.0 / control_hz)
        self.link = AutopilotLink()
        self.clock = clock if clock is not None else SwarmClock("host")
        self.clock_watch = ClockWatch()  # its steps and problems, told once each
        self.runner = EffectRunner(vehicle, SwarmStep(mission, agent_id), life, log,
                                   self._vehicle_refused, mission.flight.takeoff_altitude)
        self.poses = PosePublisher(
            agent_id, vehicle, exchange, lambda: str(self.life.state),
            lambda: self.mission.flight.pose_timeout, self._note_error, self.clock.now,
            host.monotonic,
        )
        self.intake = CommandIntake(agent_id, channel, life, self.runner, log,
                                    lambda: self.mission, self._take_mission,
                                    clock=self.clock.now, mission_loader=mission_loader,
                                    mission_digest=mission_digest)
        self.watchdog_trip: float | None = None  # set from the watchdog's thread
        self.revocations = revocations  # the ground's revocation lists (secure mode)
        self.started = host.monotonic()
        # The agent's own bounds (--max-radius, --max-altitude): no mission widens them.
        self.limits = limits
        self.last_error = ""
        self.status_seq = 0
        # Ages (s) of the neighbour poses the controller used: from the sender's stamp, and
        # from their arrival here.
        self.neighbour_ages = StreamingPercentiles()
        self.neighbour_receive_ages = StreamingPercentiles()
        self.beyond_horizon = BeyondHorizon()
        self.silent_peers: tuple[int, ...] = ()  # drawn where last heard (the log says when)
        self.compromised: tuple[int, ...] = ()  # ids heard from two processes at once
        self.world_view = world_view_of(mission, agent_id, log)  # None without a `world`
        self.outsiders_seen: tuple[OutsiderSeen, ...] = ()  # drawn this tick, nearest first

    @property
    def flight(self) -> FlightConfig:
        return self.mission.flight

    @property
    def last_ack(self) -> Ack | None:
        return self.intake.last_ack

    @property
    def commanding(self) -> bool:
        return self.runner.commanding

    @property
    def watchdog(self) -> Watchdog | None:
        return self.runner.watchdog

    @watchdog.setter
    def watchdog(self, watchdog: Watchdog | None) -> None:
        self.runner.watchdog = watchdog

    # ------------------------------------------------------------------ tasks

    async def run(self, period: float) -> None:
        """Tick at `period` s on an absolute schedule (no drift); late ticks are counted."""
        clock = self.host.monotonic
        next_due = clock()
        while True:
            now = clock()
            self.timing.record(now, next_due)
            self.tick(now)
            next_due += period
            if next_due < clock():  # far behind (a stall): restart the schedule
                next_due = clock() + period
            wait = next_due - clock()
            await asyncio.sleep(wait if wait > 0.0 else 0.0)

    async def publish_poses(self) -> None:
        """At the mission's pose rate (`observation.fadar.rate`, read at every pose)."""
        await self.poses.run(lambda: 1.0 / self.mission.fadar.rate)

    async def publish_status(self, period: float) -> None:
        while True:
            self.send_status()
            await asyncio.sleep(period)

    async def run_effects(self) -> None:
        await self.runner.run()

    # ------------------------------------------------------------------ one tick

    def tick(self, now: float) -> None:
        if self.watchdog is not None:
            self.watchdog.tick()
        try:
            self._watch_clock()
            self._watch_speakers(now)
            s = self.vehicle.snapshot()
            self._handle_commands(s, now)
            self._vehicle_events(s, now)
            self._safety(s, now)
            self._fly(s, now)
        except VehicleError as error:  # a setpoint the autopilot link did not take
            self._note_error(str(error))
        except Exception as error:  # a bug must not end an agent in the air
            self._note_error(f"control loop: {error!r}"[:300])

    def _note_error(self, error: str) -> None:
        if error != self.last_error:
            self.log.event("error", error=error, state=str(self.life.state))
        self.last_error = error

    def _fly(self, s: VehicleSnapshot, now: float) -> None:
        swarming = self.commanding and self.life.state is lc.State.SWARM
        if self.world_view is not None:  # outsiders into the picture, distances measured
            self.outsiders_seen = self.world_view.update(swarming, s, now, self.runner.swarm)
        if not self.commanding:
            return
        if swarming and s.position is not None:
            drawn = self._neighbours(now)
            dt = self.timing.periods[-1] if self.timing.periods else self.timing.period
            swarm = self.runner.swarm
            dt = 0.2 if dt > 0.2 else dt  # at most 0.2 s
            accel = swarm.step(s.position, s.velocity, s.heading, drawn.positions, dt)
            self.vehicle.command_acceleration(accel, swarm.heading_rate)
        elif self.life.state is lc.State.GOTO and self.runner.goto_ned:
            self.vehicle.command_position_ned(self.runner.goto_ned, self.runner.swarm.heading_rate)

    def _neighbours(self, now: float) -> DrawnNeighbours:
        """The drawn peers where they are now (`fadar.compensation`), their ages noted.

        Age of each pose, from the sender's stamp (the instant its autopilot's position
        reached it) to now on the synchronised clock: the whole pipeline. A pose older than
        the horizon is left out and counted once, as `pose.beyond_horizon`. Peers fallen
        silent while drawn are drawn where they were last heard (`NeighbourTable.silent`);
        the log says when that set changes (`silent_peers`)."""
        peers = self.table.drawn(now)  # drawn peers only
        silent = self.table.silent(now)
        fadar = self.mission.fadar
        drawn = draw_neighbours(peers, self.clock.now(), fadar.horizon, fadar.compensate, silent,
                                fadar.second_order, self.mission.flight.max_accel)
        if drawn.silent != self.silent_peers:
            self.silent_peers = drawn.silent
            self.log.event("silent_peers", ids=list(drawn.silent),
                           positions=[[round(c, 2) for c in n.position] for n in silent])
        for n in peers:
            if n.id in drawn.beyond and self.beyond_horizon.seen(n.id, n.seq):
                self.table.dropped["beyond_horizon"] += 1
        self.neighbour_ages.add(drawn.ages)
        heard = [now - n.received for n in peers if n.id in drawn.ids]
        self.neighbour_receive_ages.add_floats(heard)
        return drawn

    # ------------------------------------------------------------------ commands

    def _handle_commands(self, s: VehicleSnapshot, now: float) -> None:
        if self.intake.handle(lambda command: self._blocker(command, s, now)):
            self.send_status()

    def _blocker(self, command: Command, s: VehicleSnapshot, now: float) -> str:
        """Why `command` (resume, swarm on, takeoff, a target or goto point) is unsafe now
        ("" when it is not); a point or a take-off beyond the agent's own hard limits too."""
        if command.kind == "resume":
            return self._resume_blocker(s, now) or self._clock_blocker()
        if command.kind == "swarm" and command.on:
            return self._clock_blocker()
        if command.kind == "takeoff":
            altitude = command.altitude if command.altitude is not None else 0.0
            return (takeoff_limit_blocker(s.position, altitude, self.limits)
                    or self._takeoff_blocker(s, now))
        if command.kind in ("target", "goto") and command.position is not None:
            x, y, z = (float(c) for c in command.position)
            return point_refusal(self.mission, command.kind, (x, y, z), self.id, self.limits)
        return ""

    def _takeoff_blocker(self, s: VehicleSnapshot, now: float) -> str:
        """A peer in the air over our spot: current peers in an airborne state (climbing
        and landing ones too) and the silent ones where they were last heard."""
        airborne = [n for n in self.table.current(now) if n.state in AIRBORNE_STATES]
        airborne += self.table.silent(now)
        return takeoff_blocker(s.position, [(n.id, n.position) for n in airborne])

    def _resume_blocker(self, s: VehicleSnapshot, now: float) -> str:
        return resume_blocker(now, self.link.up, s.in_air, s.position_stamp, s.position,
                              self._ground_last_heard(), self.flight, self.limits)

    def _clock_blocker(self) -> str:
        return clock_blocker(self.clock.source, self.clock.estimate(),
                             self.flight.max_clock_offset)

    def _watch_clock(self) -> None:
        """A step of the clock, or a clock past the bound, in `last_error` and the log."""
        news = self.clock_watch.update(self.clock.source, self.clock.estimate(),
                                       self.flight.max_clock_offset)
        if news is not None:
            self.log.event("clock", state=str(self.life.state), **news.facts())
            if news.text:
                self.last_error = news.text

    def _watch_speakers(self, now: float) -> None:
        """A key heard from two processes at once (fadar/speakers.py): in the log, in
        `last_error` with the command that revokes it, and in a status sent at once."""
        ids = self.table.speakers.compromised(now)
        if ids != self.compromised:
            self.compromised = ids
            self.log.event("key_in_use_twice", ids=list(ids), state=str(self.life.state))
            if ids:
                self.last_error = key_in_use_text(ids)
            self.send_status()

    def _ground_last_heard(self) -> float:
        heard = self.channel.last_heard
        return heard if heard is not None else self.started

    def _take_mission(self, mission: Mission) -> None:
        """A handed-out mission (accepted on the ground) replaces the settings."""
        self.mission = mission
        self.runner.swarm = SwarmStep(mission, self.id)
        self.world_view = world_view_of(mission, self.id, self.log, self.world_view)
        self.runner.takeoff_altitude = mission.flight.takeoff_altitude
        self.table.set_known_ids(mission.agent_ids)
        self.table.peer_timeout = mission.flight.peer_timeout
        self.table.silent_hold = mission.flight.silent_peer_hold

    # ------------------------------------------------------------------ vehicle events

    def _decided(self, what: str, decision: lc.Decision, reason: str, **facts: Any) -> None:
        """Note an event's reason and carry out the decision's effects, if accepted."""
        self.last_error = reason
        self.log.event(what, reason=reason, accepted=decision.accepted,
                       state=str(self.life.state), **facts)
        if decision.accepted:
            self.runner.apply(decision.effects)

    def _failsafe(self, reason: str) -> None:
        self._decided("failsafe", self.life.on_failsafe(reason), reason)

    def _vehicle_refused(self, effect: VehicleEffect, reason: str) -> None:
        self.last_error = reason
        self.log.event("vehicle_error", effect=type(effect).__name__, error=reason)
        if isinstance(effect, lc.Takeoff):
            self.life.on_takeoff_failed(reason)
        elif isinstance(effect, lc.Goto | lc.SwarmOn):
            self._failsafe(f"offboard refused: {reason}")

    def note_watchdog(self, stalled: float) -> None:
        """Called from the watchdog thread after it braked and held."""
        self.watchdog_trip = stalled

    def _vehicle_events(self, s: VehicleSnapshot, now: float) -> None:
        change = self.link.update(now, s.connected, s.telemetry_stamp)
        if change is LinkChange.LOST:
            self._decided("link_lost", self.life.on_link_lost(), lc.LINK_LOST)
        elif change is LinkChange.REGAINED:
            decision = self.life.on_link_regained(s.in_air)
            self._decided("link_back", decision, decision.reason, in_air=s.in_air,
                          armed=s.armed, mode=s.flight_mode)
        if not self.link.up:
            return  # the snapshot is stale: nothing else is decided from it
        if self.watchdog_trip is not None or self.vehicle.setpoint_owner == "watchdog":
            self._watchdog_tripped()
            return
        r = self.runner
        event = vehicle_event(self.life.state, s, r.takeoff_altitude, r.commanding,
                              r.offboard_confirmed)
        if event is VehicleEvent.AIRBORNE:
            self.life.on_airborne()
            self.log.event("airborne", altitude=s.relative_alt)
        elif event is VehicleEvent.LANDED:
            r.stop_commanding()
            self.life.on_landed()
            self.log.event("landed")
        elif event is VehicleEvent.OFFBOARD_CONFIRMED:
            r.offboard_confirmed = True
        elif event is VehicleEvent.OFFBOARD_LOST:
            self._failsafe(f"offboard lost: flight mode {s.flight_mode}")

    def _watchdog_tripped(self) -> None:
        # The watchdog braked (and holds, or is about to): it owns the vehicle now, so no
        # Hold effect from here — that would cut the braking short.
        stalled, self.watchdog_trip = self.watchdog_trip, None
        self.runner.stop_commanding()
        reason = "control loop stalled: watchdog braked and held"
        if stalled is not None:
            reason = f"control loop stalled {stalled:.2f} s: watchdog braked and held"
        decision = self.life.on_safety_hold(reason)
        if decision.accepted or stalled is not None:
            self.last_error = reason
            stack = self.watchdog.last_stack if self.watchdog is not None else ""
            where = {"stack": stack} if stack else {}  # the stalled thread's frames
            self.log.event("watchdog", reason=reason, accepted=decision.accepted, **where)

    # ------------------------------------------------------------------ safety

    def _safety(self, s: VehicleSnapshot, now: float) -> None:
        if self.exchange.duplicate_id and not self.life.duplicate:
            reason = f"another process flies with id {self.id}"
            self._decided("duplicate_id", self.life.on_duplicate_id(reason), reason)
        own = self.revocations.own_revoked if self.revocations is not None else ""
        if own and not self.life.revoked:
            self._decided("revoked", self.life.on_revoked(own), own)
        if not self.life.airborne:
            return
        commanding = self.life.state in (lc.State.GOTO, lc.State.SWARM)
        verdict = airborne_verdict(now, commanding, self._ground_last_heard(),
                                   s.position_stamp, s.position, self.flight,
                                   self.limits)
        if verdict.reaction is Reaction.LAND:
            decision = self.life.on_safety_land(verdict.reason)
        elif verdict.reaction is Reaction.HOLD:
            decision = self.life.on_safety_hold(verdict.reason)
        else:
            return
        if decision.accepted:
            self._decided("safety", decision, verdict.reason)

    # ------------------------------------------------------------------ status

    def dropped(self) -> dict[str, int]:
        """Dropped input by key kind and reason: `pose.<reason>`, `cmd.<reason>`,
        `crl.<reason>` (revocation lists the guard refused)."""
        counts = {f"pose.{k}": int(n) for k, n in self.table.dropped.items() if n}
        counts.update({f"cmd.{k}": int(n) for k, n in self.channel.dropped.items() if n})
        if self.revocations is not None:
            counts.update({f"crl.{k}": int(n) for k, n in self.revocations.dropped.items() if n})
        return counts

    def send_status(self) -> None:
        self.status_seq += 1
        try:
            status = build_status(self, self.status_seq)
            self.status.publish(status)
        except Exception as error:
            self._note_error(f"status publish: {error}")
            return
        if self.status_seq % 4 == 0:
            self.log.event(
                "loop", period=self.timing.mean, jitter=self.timing.jitter,
                missed=self.timing.missed, iterations=self.timing.iterations,
                state=str(self.life.state), neighbours=len(status.neighbours),
                clock_offset=status.clock_offset, clock_spread=status.clock_spread,
            )

    def log_summary(self) -> None:
        """The run's loop timing and the ages of the neighbour poses the controller used."""
        self.log.event("summary", **run_summary(self), dropped=self.dropped())
