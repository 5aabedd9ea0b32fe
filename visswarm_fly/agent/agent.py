"""The onboard agent: one asyncio process per vehicle.

Start-up: open the Zenoh session; refuse to run if another process holds our id's
liveliness token; get the mission (`--mission FILE`, or wait for the ground station's
hand-out); connect the vehicle and wait until it is healthy; start the FADAR exchange
(pose out at 10 Hz, neighbours in), the watchdog thread, status at 2 Hz, and the 30 Hz
control loop (`ControlLoop.tick`, in `agent/control_loop.py`). Until a mission is there the
agent publishes status `idle` with reason "no mission" at 2 Hz. Shutdown (Ctrl-C, SIGTERM,
seen on a thread of their own, `agent/stop_signals.py`): if we were commanding offboard,
hold; then close everything; a shutdown still running 7 s after the signal, or a second
signal, ends the process at once (exit 3, the threads' stacks on stderr). No error ends the
agent while its vehicle is armed (a crashed task is logged and started again); the log's
`stop` event carries the real exit status. Where the mission comes from:
`agent/mission_wait.py`; the flying agent's tasks: `agent/task_supervisor.py`.
"""

from __future__ import annotations

import asyncio
import contextlib
import faulthandler
import os
import signal
import sys
import time
from collections.abc import Awaitable
from typing import TYPE_CHECKING

from visswarm_fly.agent.autopilot_port import AutopilotPort, outsider_table
from visswarm_fly.agent.clock import SwarmClock
from visswarm_fly.agent.control_loop import ControlLoop
from visswarm_fly.agent.mavsdk_calls import VehicleError
from visswarm_fly.agent.mission_wait import MissionSource
from visswarm_fly.agent.options import AgentOptions, AgentPorts
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.stop_signals import FORCED_EXIT, StopSignals, end_now
from visswarm_fly.agent.task_supervisor import TaskSupervisor
from visswarm_fly.decisions.lifecycle import Lifecycle
from visswarm_fly.errors import InputError
from visswarm_fly.fadar.exchange import CommandChannel, FadarExchange, StatusPublisher, id_in_use
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.fadar.session import open_session
from visswarm_fly.fadar.session_port import Session
from visswarm_fly.jit import compiler
from visswarm_fly.mission.schema import Mission
from visswarm_fly.security.revocations import RevocationFeed

if TYPE_CHECKING:  # MAVSDK itself is imported when its log is routed (start-up cost)
    from mavsdk import LogLevel

TEST_HOOKS_ENV = "VISSWARM_TEST_HOOKS"  # "1": SIGUSR1 blocks the loop (the stalled-loop test)
TEST_STALL_ENV = "VISSWARM_TEST_STALL"  # seconds of that blocking pause (default 2)


class Agent:
    """One agent process: `run()` (or `run_node(session)` on an open session) until a stop
    signal or an exit; `exit_code` is the process's exit status."""

    def __init__(self, options: AgentOptions, ports: AgentPorts | None = None) -> None:
        self.options = options
        self.ports = ports or AgentPorts()
        self.log = RunLog(options.log_dir, options.agent_id, self.ports.clock)
        self.control: ControlLoop | None = None  # once it flies (for a rehearsal's report)
        self.stop = asyncio.Event()
        self.exit_code = 0
        self.revocations: RevocationFeed | None = None  # the ground's lists (secure mode)

    async def run(self) -> int:
        """The agent as a process: stop signals, MAVSDK's log lines, its own Zenoh session."""
        o = self.options
        loop = asyncio.get_running_loop()
        self._watch_stop_signals(loop)
        self._route_mavsdk_logs()
        session = await asyncio.to_thread(open_session, o.zenoh)
        return await self.run_node(session)

    async def run_node(self, session: Session) -> int:
        """The agent on an open `session` (closed here when it ends)."""
        o = self.options
        loop = asyncio.get_running_loop()
        self.log.event("start", swarm=o.swarm, connect=o.connect, mission=o.mission_path,
                       secured=o.codec.secure, kernels=compiler.MODE)
        try:
            if await id_in_use(session, o.swarm, o.agent_id,
                               monotonic=self.ports.clock.monotonic,
                               run_blocking=self.ports.run_blocking):
                self.log.event("refused", reason="id in use")
                raise InputError(
                    f"--id: agent id {o.agent_id} is already in use in swarm {o.swarm!r} "
                    "(another agent holds its liveliness token)"
                )
            return await self._run_with_session(session, loop)
        except VehicleError as error:  # no autopilot, or it refused to become healthy
            self.log.event("vehicle_error", error=str(error))
            print(f"visswarm-fly agent: {error}", file=sys.stderr)
            self.exit_code = 1
            return 1
        except InputError:
            self.exit_code = 2
            raise
        except BaseException as error:
            self.exit_code = 1
            self.log.event("crash", error=repr(error))
            raise
        finally:
            await self.ports.run_blocking(session.close)
            self.log.event("stop", exit_code=self.exit_code)
            self.log.close()

    def _watch_stop_signals(self, loop: asyncio.AbstractEventLoop) -> None:
        """SIGINT/SIGTERM set `stop` through the loop; a shutdown that does not end in time
        (or a second signal) ends the process here and now (`agent/stop_signals.py`)."""
        signals: StopSignals

        def on_stop(sig: int) -> None:
            self.log.event("stop_signal", signal=signal.Signals(sig).name,
                           deadline=signals.deadline)
            # The backstop needs no interpreter at all: should even our own thread not get
            # to run, faulthandler's C thread writes the stacks and exits a little later.
            faulthandler.dump_traceback_later(signals.deadline + 3.0, exit=True, file=sys.stderr)
            loop.call_soon_threadsafe(self.stop.set)

        def on_late(why: str) -> None:
            self.log.event("shutdown_forced", reason=why, exit_code=FORCED_EXIT)
            end_now(f"shutdown forced: {why}", loop)

        signals = StopSignals(on_stop, on_late)
        signals.start()

    def _route_mavsdk_logs(self) -> None:
        """MAVSDK's own log lines go into our JSON log instead of stdout."""
        from mavsdk import log_subscribe

        def on_log(level: LogLevel, message: str, file: str | None, line: int) -> bool:
            self.log.event("mavsdk", level=getattr(level, "name", str(level)), message=message)
            return True  # suppress MAVSDK's default printing

        log_subscribe(on_log)

    async def _run_with_session(self, session: Session, loop: asyncio.AbstractEventLoop) -> int:
        o = self.options
        clock = self.ports.clock
        channel = CommandChannel(session, o.swarm, o.agent_id, loop, monotonic=clock.monotonic,
                                 wall=clock.time, codec=o.codec)
        channel.start()
        status = StatusPublisher(session, o.swarm, o.agent_id, o.codec)
        self.revocations = RevocationFeed.of(session, o.swarm, loop, o.codec)
        if self.revocations is not None:
            feed = self.revocations
            feed.listeners.append(
                lambda number, names: self.log.event(
                    "revocation_list", number=number, revoked=sorted(names), kept=feed.kept
                )
            )
            self.revocations.start()
        missions = MissionSource(o, self.log, clock, self.stop, channel, status, self.revocations)
        try:
            mission = await missions.get()
            if mission is None:
                return self.exit_code
            return await self._fly(session, loop, mission, missions, channel, status)
        finally:
            if self.revocations is not None:
                self.revocations.close()
            channel.close()
            status.close()

    async def _fly(
        self,
        session: Session,
        loop: asyncio.AbstractEventLoop,
        mission: Mission,
        missions: MissionSource,
        channel: CommandChannel,
        status: StatusPublisher,
    ) -> int:
        o, flight, ports = self.options, mission.flight, self.ports
        vehicle = ports.vehicle(o, mission)
        outsiders = outsider_table(vehicle)
        if outsiders is not None:  # heard / gone over ADS-B: `outsider` events
            outsiders.on_change = lambda change: self.log.event("outsider", **change.fields())
        clock = SwarmClock(o.clock, host=ports.clock.time)
        vehicle.on_unix_time = clock.on_autopilot_time  # SYSTEM_TIME from the first message
        # Pose exchange and liveliness token first: a second agent with our id started
        # while we wait for the vehicle must already see us.
        table = NeighbourTable(mission.origin, mission.agent_ids, o.agent_id,
                               peer_timeout=flight.peer_timeout,
                               silent_hold=flight.silent_peer_hold)
        exchange = FadarExchange(session, o.swarm, o.agent_id, table, loop,
                                 monotonic=ports.clock.monotonic, wall=clock.now,
                                 codec=o.codec)  # poses checked on the swarm's clock
        exchange.start()
        self.log.event("connecting", url=o.connect, direct_setpoints=vehicle.direct_setpoints)
        try:
            if not await self._until_stopped(self._connect(vehicle)):
                return self.exit_code
            if exchange.duplicate_id:
                raise InputError(f"--id: another process flies with id {o.agent_id}")
            life = Lifecycle()
            if vehicle.snapshot().in_air:  # a restarted agent: the vehicle is the autopilot's
                self.log.event("started_airborne", reason=life.on_started_airborne().reason)
            control = ControlLoop(
                o.agent_id, mission, life, vehicle, table, exchange, channel, status,
                self.log, o.control_hz, clock, ports.clock, limits=o.limits,
                revocations=self.revocations, mission_loader=missions.checked_hand_out,
                mission_digest=missions.digest,
            )
            self.control = control
            watchdog = ports.watchdog(
                flight.stall_timeout,
                flight.brake_time,
                vehicle.brake_now,
                vehicle.hold_now,
                lambda stalled: control.note_watchdog(stalled),
                ports.clock.monotonic,
            )
            control.watchdog = watchdog
            ports.settle_heap()  # start-up's heap out of the collector's full passes
            watchdog.start()
            self._install_test_hooks(loop, control)
            supervisor = TaskSupervisor(control, self.stop, self.log, o.control_hz, o.status_hz)
            try:
                await supervisor.run()
            finally:
                if supervisor.exit_code is not None:  # 1: a crash ended it; 2: a duplicate id
                    self.exit_code = supervisor.exit_code
                watchdog.stop()
                control.log_summary()
                if control.commanding:
                    with contextlib.suppress(Exception):
                        async with asyncio.timeout(5.0):  # not wait_for: agent/publishing.py
                            await ports.run_blocking(vehicle.hold_now)
                    self.log.event("shutdown_hold")
        finally:
            exchange.close()
            vehicle.close()
        return self.exit_code

    async def _connect(self, vehicle: AutopilotPort) -> None:
        o = self.options
        await vehicle.connect(o.connect_timeout)
        if vehicle.system_id != o.agent_id:
            # Our id is the vehicle's system id: anything else is a wiring mistake that
            # would put this agent's pose under another vehicle's name.
            raise InputError(
                f"--connect: the autopilot on {o.connect} has system id {vehicle.system_id}, "
                f"not --id {o.agent_id}"
            )
        await vehicle.wait_healthy(o.connect_timeout)
        self.log.event("healthy", system_id=vehicle.system_id)

    async def _until_stopped(self, work: Awaitable[None]) -> bool:
        """Run `work` unless a stop signal comes first (then False)."""
        task = asyncio.ensure_future(work)
        stop = asyncio.ensure_future(self.stop.wait())
        await asyncio.wait({task, stop}, return_when=asyncio.FIRST_COMPLETED)
        stop.cancel()
        if not task.done():
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
            return False
        task.result()
        return True

    def _install_test_hooks(self, loop: asyncio.AbstractEventLoop, control: ControlLoop) -> None:
        """Test hook (env VISSWARM_TEST_HOOKS=1 only): SIGUSR1 blocks the loop for a while."""
        if os.environ.get(TEST_HOOKS_ENV) != "1":
            return
        seconds = float(os.environ.get(TEST_STALL_ENV, "2.0"))

        def stall() -> None:
            self.log.event("test_stall", seconds=seconds)
            time.sleep(seconds)  # deliberately blocks the event loop

        loop.add_signal_handler(signal.SIGUSR1, lambda: loop.call_soon(stall))
