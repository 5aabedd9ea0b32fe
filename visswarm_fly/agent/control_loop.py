"""The agent's 30 Hz control loop: commands -> lifecycle -> safety -> controller -> setpoint.

One `tick()` per period, on the event loop, in this order:
1. tell the watchdog we are alive;
2. commands that arrived -> `lifecycle` decision -> acknowledgement in status;
3. what the vehicle did (autopilot link lost/back, airborne, landed, offboard lost,
   watchdog trip) -> lifecycle events;
4. safety checks (`safety`: ground station silent, own position stale/invalid, geofence;
   another process with our id) -> lifecycle events;
5. in `swarm`: own state + drawn neighbours -> `SwarmStep` (the core `SwarmController`)
   -> clamped NED acceleration setpoint; in `goto`: the position setpoint.
The decisions are the pure `lifecycle` and `safety`; `EffectRunner` carries out their
effects (the autopilot's part in its own task, so the loop never waits for an ACK);
`publishing` puts pose and status. A tick never raises: an autopilot error (a
`VehicleError`) or a bug is noted in `last_error` and the log, and the loop goes on.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from visswarm_fly.agent import lifecycle as lc
from visswarm_fly.agent.autopilot_link import AutopilotLink, LinkChange
from visswarm_fly.agent.effects import EffectRunner, VehicleEffect
from visswarm_fly.agent.loop_timing import LoopTiming
from visswarm_fly.agent.publishing import PosePublisher, build_status, run_summary
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.safety import (
    Reaction,
    geofence_verdict,
    ground_link_verdict,
    own_position_verdict,
    resume_blocker,
)
from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.agent.vehicle import Vehicle, VehicleError, VehicleSnapshot
from visswarm_fly.agent.watchdog import Watchdog
from visswarm_fly.fadar.exchange import CommandChannel, FadarExchange, StatusPublisher
from visswarm_fly.fadar.messages import Ack, Command
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.mission.schema import FlightConfig, Mission

AIRBORNE_FRACTION = 0.9  # of the take-off altitude at which take-off counts as done


def _vec(value: Any) -> tuple[float, float, float] | None:
    if value is None:
        return None
    x, y, z = (float(v) for v in value)
    return (x, y, z)


def request_of(command: Command, unsafe: str = "") -> lc.Request:
    return lc.Request(
        kind=command.kind,
        altitude=command.altitude,
        position=_vec(command.position),
        direction=_vec(command.direction),
        on=command.on,
        speed_target=command.speed,
        unsafe=unsafe,
    )


class ControlLoop:
    """Everything the running agent does between start-up and shutdown."""

    def __init__(
        self,
        agent_id: int,
        mission: Mission,
        life: lc.Lifecycle,
        vehicle: Vehicle,
        table: NeighbourTable,
        exchange: FadarExchange,
        channel: CommandChannel,
        status: StatusPublisher,
        log: RunLog,
        control_hz: float,
    ) -> None:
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
        self.runner = EffectRunner(vehicle, SwarmStep(mission, agent_id), life, log,
                                   self._vehicle_refused)  # fmt: skip
        self.runner.takeoff_altitude = mission.flight.takeoff_altitude
        self.poses = PosePublisher(
            agent_id, vehicle, exchange, lambda: str(self.life.state),
            lambda: self.mission.flight.pose_timeout, self._note_error,
        )  # fmt: skip
        self.watchdog_trip: float | None = None  # set from the watchdog's thread
        self.mission_loader: Callable[[str, str], Mission] | None = None
        self.mission_digest: str | None = None  # hash of the last handed-out mission text
        self.started = time.monotonic()
        self.last_error = ""
        self.last_ack: Ack | None = None
        self.status_seq = 0
        # Ages (s) of the neighbour poses the controller used: from the sender's stamp, and
        # from their arrival here.
        self.neighbour_ages: deque[float] = deque(maxlen=200_000)
        self.neighbour_receive_ages: deque[float] = deque(maxlen=200_000)

    @property
    def flight(self) -> FlightConfig:
        return self.mission.flight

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
        next_due = time.monotonic()
        while True:
            now = time.monotonic()
            self.timing.record(now, next_due)
            self.tick(now)
            next_due += period
            if next_due < time.monotonic():  # far behind (a stall): restart the schedule
                next_due = time.monotonic() + period
            await asyncio.sleep(max(0.0, next_due - time.monotonic()))

    async def publish_poses(self, period: float) -> None:
        await self.poses.run(period)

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
        if not self.commanding:
            return
        if self.life.state is lc.State.SWARM and s.position is not None:
            ids, positions = self.table.positions(now)  # drawn peers only
            # Age of each pose used, from the sender's stamp (the instant its autopilot's
            # position reached it) to now: the whole pipeline, valid when clocks agree.
            wall = time.time()
            used = [n for n in (self.table.latest(i) for i in ids) if n is not None]
            self.neighbour_ages.extend(wall - n.stamp for n in used)
            self.neighbour_receive_ages.extend(now - n.received for n in used)
            dt = self.timing.periods[-1] if self.timing.periods else self.timing.period
            swarm = self.runner.swarm
            accel = swarm.step(s.position, s.velocity, s.heading, positions, min(dt, 0.2))
            self.vehicle.command_acceleration(accel, swarm.heading_rate)
        elif self.life.state is lc.State.GOTO and self.runner.goto_ned:
            self.vehicle.command_position_ned(self.runner.goto_ned, self.runner.swarm.heading_rate)

    # ------------------------------------------------------------------ commands

    def _handle_commands(self, s: VehicleSnapshot, now: float) -> None:
        handled = False
        while not self.channel.queue.empty():
            command = self.channel.queue.get_nowait()
            if command.kind == "heartbeat":
                continue
            if command.kind == "mission":
                if command.mission_hash != self.mission_digest:  # re-sent at 1 Hz: once is enough
                    handled = True
                    self._new_mission(command)
                continue
            handled = True
            unsafe = self._resume_blocker(s, now) if command.kind == "resume" else ""
            decision = self.life.request(request_of(command, unsafe))
            self._ack(command, decision.accepted, decision.reason)
            if decision.accepted:
                self.runner.apply(decision.effects)
        if handled:
            self.send_status()

    def _resume_blocker(self, s: VehicleSnapshot, now: float) -> str:
        heard = self.channel.last_heard if self.channel.last_heard is not None else self.started
        return resume_blocker(now, self.link.up, s.in_air, s.position_stamp, s.position, heard,
                              self.flight)  # fmt: skip

    def _ack(self, command: Command, accepted: bool, reason: str) -> None:
        self.last_ack = Ack(command.seq, accepted, reason[:200], command.kind)
        self.log.event(
            "command", kind=command.kind, seq=command.seq, accepted=accepted, reason=reason,
            state=str(self.life.state),
        )  # fmt: skip

    def _new_mission(self, command: Command) -> None:
        digest = command.mission_hash or ""
        self.mission_digest = digest
        decision = self.life.request(lc.Request("mission"))
        if not decision.accepted:
            self._ack(command, False, decision.reason)
            return
        if command.mission_yaml is None or self.mission_loader is None:
            self._ack(command, False, "no mission text")
            return
        try:
            mission = self.mission_loader(command.mission_yaml, digest)
        except Exception as error:
            self._ack(command, False, f"bad mission: {error}")
            return
        if self.id not in mission.agent_ids or mission.origin != self.mission.origin:
            self._ack(command, False, "mission without this agent or with another origin")
            return
        self.mission = mission
        self.runner.swarm = SwarmStep(mission, self.id)
        self.runner.takeoff_altitude = mission.flight.takeoff_altitude
        self.table.set_known_ids(mission.agent_ids)
        self.table.peer_timeout = mission.flight.peer_timeout
        self._ack(command, True, f"mission {mission.name} {mission.settings_hash(self.id)}")

    # ------------------------------------------------------------------ vehicle events

    def _decided(self, what: str, decision: lc.Decision, reason: str, **facts: Any) -> None:
        """Note an event's reason and carry out the decision's effects, if accepted."""
        self.last_error = reason
        self.log.event(what, reason=reason, accepted=decision.accepted,
                       state=str(self.life.state), **facts)  # fmt: skip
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
                          armed=s.armed, mode=s.flight_mode)  # fmt: skip
        if not self.link.up:
            return  # the snapshot is stale: nothing else is decided from it
        if self.watchdog_trip is not None or self.vehicle.setpoint_owner == "watchdog":
            self._watchdog_tripped()
            return
        state = self.life.state
        if state is lc.State.TAKING_OFF:
            climbed = s.relative_alt >= AIRBORNE_FRACTION * self.runner.takeoff_altitude
            if s.in_air and climbed and s.flight_mode != "TAKEOFF":  # the autopilot is holding
                self.life.on_airborne()
                self.log.event("airborne", altitude=s.relative_alt)
        elif (state in lc.AIRBORNE or state is lc.State.LANDING) and (
            not s.armed or (state is lc.State.LANDING and not s.in_air)
        ):
            self.runner.stop_commanding()
            self.life.on_landed()
            self.log.event("landed")
            return
        if self.commanding and state in (lc.State.GOTO, lc.State.SWARM):
            if s.flight_mode == "OFFBOARD":
                self.runner.offboard_confirmed = True
            elif self.runner.offboard_confirmed:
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
            self.log.event("watchdog", reason=reason, accepted=decision.accepted)

    # ------------------------------------------------------------------ safety

    def _safety(self, s: VehicleSnapshot, now: float) -> None:
        if self.exchange.duplicate_id and not self.life.duplicate:
            reason = f"another process flies with id {self.id}"
            self._decided("duplicate_id", self.life.on_duplicate_id(reason), reason)
        if not self.life.airborne:
            return
        heard = self.channel.last_heard if self.channel.last_heard is not None else self.started
        ground = ground_link_verdict(now, heard, self.flight)
        if ground.reaction is Reaction.LAND:
            decision = self.life.on_safety_land(ground.reason)
            if decision.accepted:
                self._decided("safety", decision, ground.reason)
            return
        if self.life.state not in (lc.State.GOTO, lc.State.SWARM):
            return
        verdicts = [ground, own_position_verdict(now, s.position_stamp, s.position, self.flight)]
        if s.position is not None:
            verdicts.append(geofence_verdict(s.position, self.flight.geofence))
        for verdict in verdicts:
            if verdict.reaction is Reaction.HOLD:
                decision = self.life.on_safety_hold(verdict.reason)
                if decision.accepted:
                    self._decided("safety", decision, verdict.reason)
                return

    # ------------------------------------------------------------------ status

    def dropped(self) -> dict[str, int]:
        """Dropped input by key kind and reason: `pose.<reason>`, `cmd.<reason>`."""
        counts = {f"pose.{k}": int(n) for k, n in self.table.dropped.items() if n}
        counts.update({f"cmd.{k}": int(n) for k, n in self.channel.dropped.items() if n})
        return counts

    def send_status(self) -> None:
        try:
            status = build_status(self)
            self.status.publish(status)
        except Exception as error:
            self._note_error(f"status publish: {error}")
            return
        if self.status_seq % 4 == 0:
            self.log.event(
                "loop", period=self.timing.mean, jitter=self.timing.jitter,
                missed=self.timing.missed, iterations=self.timing.iterations,
                state=str(self.life.state), neighbours=len(status.neighbours),
            )  # fmt: skip

    def log_summary(self) -> None:
        """The run's loop timing and the ages of the neighbour poses the controller used."""
        self.log.event("summary", **run_summary(self), dropped=self.dropped())
