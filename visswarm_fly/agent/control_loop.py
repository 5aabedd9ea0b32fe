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
The decisions are the pure `lifecycle` and `safety`; `CommandGate` says why a command
is unsafe now, `LifecycleEvents` turns steps 3 and 4 into lifecycle events; `EffectRunner`
carries out their effects (the autopilot's part in its own task, so the loop never waits
for an ACK); `publishing` puts pose and status. A tick never raises: an autopilot error (a
`VehicleError`) or a bug is noted in `last_error` and the log, and the loop goes on.
Who commands the vehicle (the setpoint stream's holder, offboard confirmed, the watchdog's
trip) is the vehicle's `authority` (`agent.vehicle_authority`), read and changed only there.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from visswarm_fly.agent.autopilot_port import AutopilotPort
from visswarm_fly.agent.clock import ClockWatch, SwarmClock
from visswarm_fly.agent.command_gate import CommandGate
from visswarm_fly.agent.command_intake import CommandIntake
from visswarm_fly.agent.effects import EffectRunner
from visswarm_fly.agent.lifecycle_events import LifecycleEvents
from visswarm_fly.agent.loop_timing import LoopTiming
from visswarm_fly.agent.mavsdk_calls import VehicleError
from visswarm_fly.agent.percentiles import StreamingPercentiles
from visswarm_fly.agent.publishing import PosePublisher, StatusSender, run_summary
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.agent.watchdog import Watchdog
from visswarm_fly.agent.world_view import world_view_of
from visswarm_fly.decisions import lifecycle as lc
from visswarm_fly.decisions.autopilot_link import AutopilotLink
from visswarm_fly.fadar.compensation import BeyondHorizon, DrawnNeighbours, draw_neighbours
from visswarm_fly.fadar.exchange import CommandChannel, FadarExchange, StatusPublisher
from visswarm_fly.fadar.messages import Ack, OutsiderSeen
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.fadar.speakers import key_in_use_text
from visswarm_fly.mission.physical import DEFAULT_LIMITS, HardLimits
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
        self.runner = EffectRunner(
            vehicle, SwarmStep(mission, agent_id), life, log,
            lambda effect, reason: self.events.vehicle_refused(effect, reason),
            mission.flight.takeoff_altitude,
        )
        self.poses = PosePublisher(
            agent_id, vehicle, exchange, lambda: str(self.life.state),
            lambda: self.mission.flight.pose_timeout, self._note_error, self.clock.now,
            host.monotonic,
        )
        self.intake = CommandIntake(agent_id, channel, life, self.runner, log,
                                    lambda: self.mission, self._take_mission,
                                    clock=self.clock.now, mission_loader=mission_loader,
                                    mission_digest=mission_digest)
        self.revocations = revocations  # the ground's revocation lists (secure mode)
        self.started = host.monotonic()
        # The agent's own bounds (--max-radius, --max-altitude): no mission widens them.
        self.limits = limits
        self.last_error = ""
        # Ages (s) of the neighbour poses the controller used: from the sender's stamp, and
        # from their arrival here.
        self.neighbour_ages = StreamingPercentiles()
        self.neighbour_receive_ages = StreamingPercentiles()
        self.beyond_horizon = BeyondHorizon()
        self.silent_peers: tuple[int, ...] = ()  # drawn where last heard (the log says when)
        self.compromised: tuple[int, ...] = ()  # ids heard from two processes at once
        self.world_view = world_view_of(mission, agent_id, log)  # None without a `world`
        self.outsiders_seen: tuple[OutsiderSeen, ...] = ()  # drawn this tick, nearest first
        self.gate = CommandGate(agent_id, lambda: self.mission, table, self.link, self.clock,
                                limits, self._ground_last_heard)
        self.events = LifecycleEvents(agent_id, life, vehicle, self.runner, exchange, self.link,
                                      log, lambda: self.mission.flight, self._ground_last_heard,
                                      self._note, limits, revocations)
        self.statuses = StatusSender(self, status, log, self._note_error)

    @property
    def flight(self) -> FlightConfig:
        return self.mission.flight

    @property
    def last_ack(self) -> Ack | None:
        return self.intake.last_ack

    @property
    def commanding(self) -> bool:
        return self.vehicle.authority.commanding

    @property
    def watchdog(self) -> Watchdog | None:
        return self.runner.watchdog

    @watchdog.setter
    def watchdog(self, watchdog: Watchdog | None) -> None:
        self.runner.watchdog = watchdog

    def note_watchdog(self, stalled: float) -> None:
        """Called from the watchdog thread after it braked and held."""
        self.events.note_watchdog(stalled)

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
            self.events.vehicle_events(s, now)
            self.events.safety_events(s, now)
            self._fly(s, now)
        except VehicleError as error:  # a setpoint the autopilot link did not take
            self._note_error(str(error))
        except Exception as error:  # a bug must not end an agent in the air
            self._note_error(f"control loop: {error!r}"[:300])

    def _note_error(self, error: str) -> None:
        if error != self.last_error:
            self.log.event("error", error=error, state=str(self.life.state))
        self.last_error = error

    def _note(self, text: str) -> None:
        """`text` (an event's reason, an error) becomes `last_error`, without a log event."""
        self.last_error = text

    def _fly(self, s: VehicleSnapshot, now: float) -> None:
        swarming = self.vehicle.authority.current.swarming(self.life.state)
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
        if self.intake.handle(lambda command: self.gate.blocker(command, s, now)):
            self.send_status()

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
        self.statuses.send()

    def log_summary(self) -> None:
        """The run's loop timing and the ages of the neighbour poses the controller used."""
        self.log.event("summary", **run_summary(self), dropped=self.dropped())
