"""What the agent puts on the network: its pose (pose/<id>, at the mission's
`observation.fadar.rate`, 10 Hz by default), status (status/<id>, 2 Hz).

`PosePublisher` sends the own position just after each fresh autopilot fix, stamped when
the fix arrived, with the agent's lifecycle state (peers draw it only when airborne and
not climbing or landing); a stale or non-finite own position is never sent. `build_status`
and `run_summary` are pure reads of a `LoopReport` (what the running `ControlLoop` shows of
itself); `StatusSender` numbers the loop's statuses and puts them. A publish error is
noted, never raised.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from visswarm_fly.agent.autopilot_port import AutopilotPort
from visswarm_fly.agent.clock import SwarmClock
from visswarm_fly.agent.command_intake import CommandIntake
from visswarm_fly.agent.effects import EffectRunner
from visswarm_fly.agent.loop_timing import LoopTiming
from visswarm_fly.agent.percentiles import StreamingPercentiles
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.agent.world_view import WorldView
from visswarm_fly.decisions import lifecycle as lc
from visswarm_fly.decisions.autopilot_link import AutopilotLink
from visswarm_fly.fadar.exchange import FadarExchange, StatusPublisher
from visswarm_fly.fadar.messages import Ack, OutsiderSeen, Pose, Status
from visswarm_fly.fadar.neighbour_table import Neighbour, NeighbourTable
from visswarm_fly.mission.schema import Mission
from visswarm_fly.timebase import Clock

Vec3 = tuple[float, float, float]


def _vec(value: np.ndarray | None) -> Vec3 | None:
    if value is None:
        return None
    x, y, z = (float(v) for v in value)
    return (x, y, z)


class PosePublisher:
    """The own pose, at most `1/period` Hz, each just after a fresh fix (waits ≤ 50 ms)."""

    def __init__(
        self,
        agent_id: int,
        vehicle: AutopilotPort,
        exchange: FadarExchange,
        state: Callable[[], str],
        pose_timeout: Callable[[], float],
        on_error: Callable[[str], None],
        wall: Callable[[], float] = time.time,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.id = agent_id
        self.monotonic = monotonic  # s, the machine's (or a rehearsal's) monotonic clock
        self.vehicle = vehicle
        self.exchange = exchange
        self.state = state  # the lifecycle state to put in each pose
        self.pose_timeout = pose_timeout  # s: an older own position is not sent
        self.on_error = on_error
        self.wall = wall  # unix s, the synchronised clock (`agent.clock`): the poses' stamps
        self.seq = 0

    async def run(self, period: Callable[[], float]) -> None:
        """Publish every `period()` s (the mission's rate may change with a hand-out)."""
        loop = asyncio.get_running_loop()
        fresh_fix = asyncio.Event()
        # Only a fix that arrives while a pose is due wakes the loop (10 of the 30 fixes a
        # second): each wake-up from MAVSDK's thread costs both threads a pipe write/read.
        waiting = [False]

        def on_position() -> None:
            if waiting[0]:
                loop.call_soon_threadsafe(fresh_fix.set)

        self.vehicle.on_position = on_position
        try:
            clock = self.monotonic
            next_due = clock()
            while True:
                await asyncio.sleep(max(0.0, next_due - clock()))
                fresh_fix.clear()
                waiting[0] = True
                # asyncio.timeout, never wait_for: Python 3.11's wait_for returns the result
                # instead of raising when it is cancelled in the instant its future is done
                # (a fix arriving with the shutdown's cancel), and this loop then ran on
                # forever: the agent never stopped (tests/agent/test_cancellation.py).
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(0.05):
                        await fresh_fix.wait()
                waiting[0] = False
                step = period()
                next_due += step
                if next_due < clock():
                    next_due = clock() + step
                self.publish(self.vehicle.snapshot(), clock(), self.wall())
        finally:
            self.vehicle.on_position = None

    def pose_of(self, s: VehicleSnapshot, now: float, wall: float) -> Pose | None:
        """The pose to send for snapshot `s` at `now` (monotonic s) / `wall` (unix s), or
        None when the own position is missing, non-finite or older than the pose timeout."""
        age = now - s.position_stamp if s.position_stamp is not None else math.inf
        finite = math.isfinite(s.lat) and math.isfinite(s.lon) and math.isfinite(s.alt)
        if s.position is None or age > self.pose_timeout() or not finite:
            return None
        self.seq += 1
        v = s.velocity_ned
        return Pose(
            id=self.id, seq=self.seq, stamp=wall - age,  # when the autopilot's fix arrived
            lat=s.lat, lon=s.lon, alt=s.alt, vel_ned=(float(v[0]), float(v[1]), float(v[2])),
            fix_type=s.fix_type, state=self.state(),
        )

    def publish(self, s: VehicleSnapshot, now: float, wall: float) -> None:
        pose = self.pose_of(s, now, wall)
        if pose is None:
            return  # never re-publish a stale own position as if it were new
        try:
            self.exchange.publish(pose)
        except Exception as error:  # never let a network hiccup stop the agent
            self.on_error(f"pose publish: {error}")


def _clock(seconds: float | None) -> float | None:
    """A clock figure for the status: µs resolution, within the schema's bound."""
    return None if seconds is None else round(max(-1.0e9, min(1.0e9, seconds)), 6)


def pose_ages(peers: list[Neighbour], wall: float) -> dict[int, float]:
    """id -> s from each peer's pose stamp to `wall` (unix s, the synchronised clock), ms
    resolution; negative when the clocks disagree by more than the age."""
    return {n.id: round(max(-1.0e9, min(1.0e9, wall - n.stamp)), 3) for n in peers}


class LoopReport(Protocol):
    """What the running control loop shows of itself to its status and its run summary."""

    @property
    def id(self) -> int: ...
    @property
    def mission(self) -> Mission: ...
    @property
    def host(self) -> Clock: ...
    @property
    def clock(self) -> SwarmClock: ...
    @property
    def vehicle(self) -> AutopilotPort: ...
    @property
    def life(self) -> lc.Lifecycle: ...
    @property
    def runner(self) -> EffectRunner: ...
    @property
    def intake(self) -> CommandIntake: ...
    @property
    def table(self) -> NeighbourTable: ...
    @property
    def timing(self) -> LoopTiming: ...
    @property
    def link(self) -> AutopilotLink: ...
    @property
    def last_error(self) -> str: ...
    @property
    def last_ack(self) -> Ack | None: ...
    @property
    def compromised(self) -> tuple[int, ...]: ...
    @property
    def outsiders_seen(self) -> tuple[OutsiderSeen, ...]: ...
    @property
    def neighbour_ages(self) -> StreamingPercentiles: ...
    @property
    def neighbour_receive_ages(self) -> StreamingPercentiles: ...
    @property
    def world_view(self) -> WorldView | None: ...
    def dropped(self) -> dict[str, int]: ...


def build_status(loop: LoopReport, seq: int) -> Status:
    """Status number `seq` of `loop` now (positions ENU about the mission origin, m, m/s)."""
    s = loop.vehicle.snapshot()
    now = loop.host.monotonic()
    target = loop.runner.swarm.target if loop.life.state is lc.State.SWARM else None
    clock = loop.clock.estimate()
    return Status(
        id=loop.id,
        seq=seq,
        stamp=loop.host.time(),
        state=str(loop.life.state),
        flight_mode=s.flight_mode,
        armed=s.armed,
        in_air=s.in_air,
        swarm_on=loop.life.swarm_on,
        target=target,
        position=_vec(s.position),
        velocity=_vec(np.clip(s.velocity, -99.0, 99.0)),  # the schema bounds speeds at 100
        neighbours={k: round(a, 3) for k, a in loop.table.ages(now).items()},
        loop_period=loop.timing.mean,
        loop_jitter=loop.timing.jitter,
        dropped=loop.dropped(),
        last_error=loop.last_error[:400],
        settings_hash=loop.mission.settings_hash(loop.id),
        ack=loop.last_ack,
        battery=None if s.battery is None else min(100.0, max(0.0, s.battery)),
        reason=loop.life.reason[:400],
        clock_offset=_clock(clock.offset),
        clock_spread=_clock(clock.spread),
        late_commands=loop.intake.schedule.late or None,
        command_delay=_clock(loop.intake.schedule.delay),
        pose_ages=pose_ages(loop.table.current(now), loop.clock.now()) or None,
        compromised=loop.compromised,
        outsiders=loop.outsiders_seen,
    )


def run_summary(loop: LoopReport) -> dict[str, object]:
    """Loop-period percentiles, missed deadlines, ages (s) of the neighbour poses used.

    `age_*`: from the sender's stamp (when its autopilot's position reached it) to the
    moment of use; `receive_age_*`: from the pose's arrival at this agent. With a mission
    `world`: `closest_outsider` and `closest_obstacle` (m, least over the swarm ticks; null:
    never measured; `agent.world_view`).
    """
    summary: dict[str, object] = dict(loop.timing.summary())
    kinds = (("age", loop.neighbour_ages), ("receive_age", loop.neighbour_receive_ages))
    for name, ages in kinds:
        if ages.count:
            summary[f"{name}_p50"] = ages.percentile(50)
            summary[f"{name}_p99"] = ages.percentile(99)
    summary["link_losses"] = loop.link.losses
    if loop.world_view is not None:
        summary.update(loop.world_view.summary())
    return summary


class StatusSender:
    """The loop's statuses on status/<id>: each `send()` builds the next one (numbered
    from 1, `seq`) from `loop` and puts it; every 4th is also a `loop` event in the log
    (loop period and jitter s, missed deadlines, clock offset and spread s)."""

    def __init__(self, loop: LoopReport, publisher: StatusPublisher, log: RunLog,
                 on_error: Callable[[str], None]) -> None:
        self.loop = loop
        self.publisher = publisher
        self.log = log
        self.on_error = on_error
        self.seq = 0

    def send(self) -> None:
        self.seq += 1
        loop = self.loop
        try:
            status = build_status(loop, self.seq)
            self.publisher.publish(status)
        except Exception as error:
            self.on_error(f"status publish: {error}")
            return
        if self.seq % 4 == 0:
            timing = loop.timing
            self.log.event(
                "loop", period=timing.mean, jitter=timing.jitter,
                missed=timing.missed, iterations=timing.iterations,
                state=str(loop.life.state), neighbours=len(status.neighbours),
                clock_offset=status.clock_offset, clock_spread=status.clock_spread,
            )
