"""The agent's 30 Hz control loop: commands -> lifecycle -> safety -> controller -> setpoint.

One `tick()` per period, on the event loop:
1. tell the watchdog we are alive, record the timing;
2. handle the commands that arrived (lifecycle decision, acknowledgement in status);
3. notice what the vehicle did (airborne, landed, offboard lost, link lost, watchdog);
4. safety checks (ground station silent, own position stale/invalid, geofence);
5. in `swarm`: own state + neighbour table -> `SwarmStep` (the core `SwarmController`)
   -> clamp -> NED acceleration setpoint; in `goto`: the position setpoint.
Effects that wait for the autopilot (arm, take off, mode changes) run one after another in
`run_effects()`, so the loop never waits for an ACK.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from visswarm_fly.agent import lifecycle as lc
from visswarm_fly.agent.control_loop import LoopTiming, SwarmStep
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.safety import (
    Reaction,
    geofence_verdict,
    ground_link_verdict,
    own_position_verdict,
)
from visswarm_fly.agent.status_report import build_status, run_summary
from visswarm_fly.agent.vehicle import Vehicle, VehicleError
from visswarm_fly.agent.watchdog import Watchdog
from visswarm_fly.fadar.exchange import CommandChannel, FadarExchange, StatusPublisher
from visswarm_fly.fadar.messages import Ack, Command, Pose
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.mission.schema import Mission

LINK_TIMEOUT = 1.0  # s without autopilot telemetry in the air: link lost
AIRBORNE_FRACTION = 0.9  # of the take-off altitude at which take-off counts as done
VehicleEffect = lc.Takeoff | lc.Hold | lc.Land | lc.Goto | lc.SwarmOn | lc.StopCommanding


def _vec(value: Any) -> tuple[float, float, float] | None:
    if value is None:
        return None
    x, y, z = (float(v) for v in value)
    return (x, y, z)


def request_of(command: Command) -> lc.Request:
    return lc.Request(
        kind=command.kind,
        altitude=command.altitude,
        position=_vec(command.position),
        direction=_vec(command.direction),
        on=command.on,
        speed_target=command.speed,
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
        self.flight = mission.flight
        self.life = life
        self.vehicle = vehicle
        self.table = table
        self.exchange = exchange
        self.channel = channel
        self.status = status
        self.log = log
        self.swarm = SwarmStep(mission, agent_id)
        self.timing = LoopTiming(1.0 / control_hz)
        self.watchdog: Watchdog | None = None
        self.mission_loader: Callable[[str, str], Mission] | None = None
        self.effects: asyncio.Queue[VehicleEffect] = asyncio.Queue()
        self.commanding = False  # the loop sends setpoints (goto or swarm)
        self.offboard_confirmed = False  # the autopilot reported OFFBOARD since we entered it
        self.goto_ned: tuple[float, float, float] | None = None
        self.takeoff_altitude = self.flight.takeoff_altitude
        self.started = time.monotonic()
        self.last_tick = self.started
        self.last_error = ""
        self.last_ack: Ack | None = None
        # Ages (s) of the neighbour poses the controller used: from the sender's stamp, and
        # from their arrival here.
        self.neighbour_ages: deque[float] = deque(maxlen=200_000)
        self.neighbour_receive_ages: deque[float] = deque(maxlen=200_000)
        self.pose_seq = 0
        self.status_seq = 0
        self.watchdog_trip: float | None = None
        self.mission_digest: str | None = None  # hash of the last handed-out mission text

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
        """Own pose at 1/`period` Hz, each one sent just after a fresh autopilot position
        (waiting at most 50 ms for it), so the pose is as young as it can be."""
        loop = asyncio.get_running_loop()
        fresh_fix = asyncio.Event()
        self.vehicle.on_position = lambda: loop.call_soon_threadsafe(fresh_fix.set)
        try:
            await self._publish_poses(period, fresh_fix)
        finally:
            self.vehicle.on_position = None

    async def _publish_poses(self, period: float, fresh_fix: asyncio.Event) -> None:
        next_due = time.monotonic()
        while True:
            await asyncio.sleep(max(0.0, next_due - time.monotonic()))
            fresh_fix.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(fresh_fix.wait(), 0.05)
            next_due += period
            if next_due < time.monotonic():
                next_due = time.monotonic() + period
            s = self.vehicle.snapshot()
            stamp = s.position_stamp
            age = time.monotonic() - stamp if stamp is not None else math.inf
            finite = all(math.isfinite(x) for x in (s.lat, s.lon, s.alt))
            # Never re-publish a stale own position as if it were new.
            if s.position is not None and age <= self.flight.pose_timeout and finite:
                self.pose_seq += 1
                vel = tuple(float(x) for x in s.velocity_ned)
                # Stamped when the autopilot's position arrived, not when it is sent.
                measured = time.time() - age
                pose = Pose(
                    id=self.id, seq=self.pose_seq, stamp=measured, lat=s.lat, lon=s.lon,
                    alt=s.alt, vel_ned=(vel[0], vel[1], vel[2]), fix_type=s.fix_type,
                )  # fmt: skip
                try:
                    self.exchange.publish(pose)
                except Exception as error:  # never let a network hiccup stop the agent
                    self.last_error = f"pose publish: {error}"

    async def publish_status(self, period: float) -> None:
        while True:
            self.send_status()
            await asyncio.sleep(period)

    async def run_effects(self) -> None:
        while True:
            effect = await self.effects.get()
            try:
                await self._carry_out(effect)
            except VehicleError as error:
                self._vehicle_refused(effect, str(error))

    # ------------------------------------------------------------------ one tick

    def tick(self, now: float) -> None:
        if self.watchdog is not None:
            self.watchdog.tick()
        self.last_tick = now
        self._handle_commands()
        s = self.vehicle.snapshot()
        self._vehicle_events(s, now)
        self._safety(s, now)
        if self.commanding and self.life.state is lc.State.SWARM:
            self._fly_swarm(s, now)
        elif self.commanding and self.life.state is lc.State.GOTO and self.goto_ned:
            self.vehicle.command_position_ned(self.goto_ned, self.swarm.heading_rate)

    def _fly_swarm(self, s: Any, now: float) -> None:
        if s.position is None:
            return
        ids, positions = self.table.positions(now)
        # Age of each pose used, from the sender's stamp (the instant its autopilot's
        # position reached it) to now: the whole pipeline, valid when clocks agree (one
        # machine, or NTP/PTP-synchronised vehicles).
        wall = time.time()
        used = [n for n in (self.table.latest(i) for i in ids) if n is not None]
        self.neighbour_ages.extend(wall - n.stamp for n in used)
        self.neighbour_receive_ages.extend(now - n.received for n in used)
        dt = self.timing.periods[-1] if self.timing.periods else self.timing.period
        accel = self.swarm.step(s.position, s.velocity, s.heading, positions, min(dt, 0.2))
        self.vehicle.command_acceleration(accel, self.swarm.heading_rate)

    # ------------------------------------------------------------------ commands

    def _handle_commands(self) -> None:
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
            decision = self.life.request(request_of(command))
            self._ack(command, decision.accepted, decision.reason)
            if decision.accepted:
                self._apply(decision.effects)
        if handled:
            self.send_status()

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
        self.mission, self.flight = mission, mission.flight
        self.swarm = SwarmStep(mission, self.id)
        self.table.set_known_ids(mission.agent_ids)
        self.table.peer_timeout = mission.flight.peer_timeout
        self._ack(command, True, f"mission {mission.name} {mission.settings_hash(self.id)}")

    def _apply(self, effects: tuple[lc.Effect, ...]) -> None:
        """The immediate part of each effect here; the autopilot part goes to `run_effects`."""
        for effect in effects:
            if isinstance(effect, lc.SetTarget):
                self.swarm.set_target(effect.position)
            elif isinstance(effect, lc.SetDirection):
                self.swarm.set_direction(effect.direction)
            elif isinstance(effect, lc.Release):
                self.swarm.release()
            elif isinstance(effect, lc.SetSpeed):
                self.swarm.set_speed(effect.on, effect.target)
            elif isinstance(effect, lc.SwarmOff):
                self._stop_commanding()
            elif isinstance(effect, lc.SwarmOn):
                position = self.vehicle.snapshot().position
                if position is not None:
                    self.swarm.start(position)  # target := where we are now, at once
                else:
                    self.swarm.release()  # no stale target; the worker then refuses
                self.goto_ned = None
                self.effects.put_nowait(effect)
            else:
                if isinstance(effect, lc.Hold | lc.Land | lc.StopCommanding | lc.Goto):
                    self._stop_commanding()
                if isinstance(effect, lc.Takeoff):
                    self.takeoff_altitude = effect.altitude
                self.effects.put_nowait(effect)

    def _stop_commanding(self) -> None:
        self.commanding = False
        self.offboard_confirmed = False
        if self.watchdog is not None:
            self.watchdog.disarm()
        self.swarm.stop()

    async def _carry_out(self, effect: VehicleEffect) -> None:
        v = self.vehicle
        self.log.event("effect", effect=type(effect).__name__, state=str(self.life.state))
        if isinstance(effect, lc.Takeoff):
            await v.takeoff(effect.altitude)
        elif isinstance(effect, lc.Hold):
            await v.hold()
        elif isinstance(effect, lc.Land):
            await v.land()
        elif isinstance(effect, lc.StopCommanding):
            v.release_setpoints()
        elif isinstance(effect, lc.Goto):
            target = v.local_ned_of(effect.position)
            if target is None:
                raise VehicleError("goto: own position unknown")
            self.goto_ned = target
            await self._enter_offboard(lambda: v.command_position_ned(target))
        elif isinstance(effect, lc.SwarmOn):
            if self.swarm.target is None and self.swarm.direction is None:
                raise VehicleError("swarm on: own position unknown")
            await self._enter_offboard(lambda: v.command_acceleration(np.zeros(3), 0.0))
            swarming = self.commanding and self.life.state is lc.State.SWARM
            if self.watchdog is not None and swarming:
                self.watchdog.arm()

    async def _enter_offboard(self, first_setpoint: Callable[[], bool]) -> None:
        self.vehicle.take_setpoints()
        first_setpoint()
        self.commanding = True
        if self.vehicle.snapshot().flight_mode != "OFFBOARD":
            self.offboard_confirmed = False
            for _ in range(3):  # PX4 wants a setpoint stream before the switch
                first_setpoint()
                await asyncio.sleep(0.05)
            await self.vehicle.enter_offboard()

    def _vehicle_refused(self, effect: VehicleEffect, reason: str) -> None:
        self.last_error = reason
        self.log.event("vehicle_error", effect=type(effect).__name__, error=reason)
        if isinstance(effect, lc.Takeoff):
            self.life.on_takeoff_failed(reason)
        elif isinstance(effect, lc.Goto | lc.SwarmOn):
            self._failsafe(f"offboard refused: {reason}")

    # ------------------------------------------------------------------ vehicle events

    def _failsafe(self, reason: str) -> None:
        decision = self.life.on_failsafe(reason)
        self.last_error = reason
        self.log.event("failsafe", reason=reason, accepted=decision.accepted)
        if decision.accepted:
            self._apply(decision.effects)

    def note_watchdog(self, stalled: float) -> None:
        """Called from the watchdog thread after it braked and held."""
        self.watchdog_trip = stalled

    def _vehicle_events(self, s: Any, now: float) -> None:
        state = self.life.state
        if self.watchdog_trip is not None or self.vehicle.setpoint_owner == "watchdog":
            # The watchdog braked (and holds, or is about to): it owns the vehicle now, so
            # no Hold effect from here — that would cut the braking short.
            stalled, self.watchdog_trip = self.watchdog_trip, None
            self._stop_commanding()
            reason = "control loop stalled: watchdog braked and held"
            if stalled is not None:
                reason = f"control loop stalled {stalled:.2f} s: watchdog braked and held"
            decision = self.life.on_safety_hold(reason)
            if decision.accepted or stalled is not None:
                self.last_error = reason
                self.log.event("watchdog", reason=reason, accepted=decision.accepted)
            return
        if state is lc.State.TAKING_OFF:
            climbed = s.relative_alt >= AIRBORNE_FRACTION * self.takeoff_altitude
            if s.in_air and climbed and s.flight_mode != "TAKEOFF":  # the autopilot is holding
                self.life.on_airborne()
                self.log.event("airborne", altitude=s.relative_alt)
        elif (state in lc.AIRBORNE or state is lc.State.LANDING) and (
            not s.armed or (state is lc.State.LANDING and not s.in_air)
        ):
            self._stop_commanding()
            self.life.on_landed()
            self.log.event("landed")
            return
        if self.commanding and state in (lc.State.GOTO, lc.State.SWARM):
            if s.flight_mode == "OFFBOARD":
                self.offboard_confirmed = True
            elif self.offboard_confirmed:
                self._failsafe(f"offboard lost: flight mode {s.flight_mode}")
                return
        if self.life.airborne:
            stamp = s.telemetry_stamp
            lost = not s.connected or stamp is None or now - stamp > LINK_TIMEOUT
            if lost and self.life.state is not lc.State.FAILSAFE:
                self._failsafe("autopilot link lost")

    # ------------------------------------------------------------------ safety

    def _safety(self, s: Any, now: float) -> None:
        if not self.life.airborne:
            return
        heard = self.channel.last_heard if self.channel.last_heard is not None else self.started
        ground = ground_link_verdict(now, heard, self.flight)
        if ground.reaction is Reaction.LAND:
            decision = self.life.on_safety_land(ground.reason)
            if decision.accepted:
                self._safety_reaction(decision, ground.reason)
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
                    self._safety_reaction(decision, verdict.reason)
                return

    def _safety_reaction(self, decision: lc.Decision, reason: str) -> None:
        self.last_error = reason
        self.log.event("safety", reason=reason, state=str(self.life.state))
        self._apply(decision.effects)

    # ------------------------------------------------------------------ status

    def dropped(self) -> dict[str, int]:
        """Dropped input by key kind and reason: `pose.<reason>`, `cmd.<reason>`."""
        counts = {f"pose.{k}": int(n) for k, n in self.table.dropped.items() if n}
        counts.update({f"cmd.{k}": int(n) for k, n in self.channel.dropped.items() if n})
        return counts

    def send_status(self) -> None:
        status = build_status(self)
        try:
            self.status.publish(status)
        except Exception as error:
            self.last_error = f"status publish: {error}"
        if self.status_seq % 4 == 0:
            self.log.event(
                "loop", period=self.timing.mean, jitter=self.timing.jitter,
                missed=self.timing.missed, iterations=self.timing.iterations,
                state=str(self.life.state), neighbours=len(status.neighbours),
            )  # fmt: skip

    def log_summary(self) -> None:
        """The run's loop timing and the ages of the neighbour poses the controller used."""
        self.log.event("summary", **run_summary(self), dropped=self.dropped())
