"""Many simulated vehicles in one process, driven by one scheduler thread.

`FleetConfig` says where the vehicles live (homes), how they fly (physics rate, lag,
wind, battery, parameter overrides) and where they talk (ports, extra outputs, tlogs);
`load_fleet_file` reads it from YAML (both in `sitl.fleet_config`). `Fleet` runs it in real
time: every physics tick (default 100 Hz) it steps every vehicle and sends the
telemetry that is due, and between ticks it waits on all sockets at once. Received
datagrams are always handed to the vehicles before the physics ticks that are due, so a
process that runs late does not take setpoints that did arrive for a lost link.
The scheduler's time comes from the clock `run` is given; `serve(now)` is one pass of
it, which a test drives with a clock of its own (lockstep).
"""

from __future__ import annotations

import logging
import selectors
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Unpack

from visswarm_fly.sitl.fleet_config import FleetChanges, FleetConfig
from visswarm_fly.sitl.link import VehicleLink
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.sitl.traffic import TrafficClock
from visswarm_fly.sitl.vehicle import Vehicle

log = logging.getLogger("visswarm_fly.sitl")

MAX_CATCH_UP_S = 1.0  # further behind than this: drop the lost time instead of catching up
WALL_SLACK_S = 0.05  # s: the GNSS time follows the wall clock when further from it than this
MAX_TICKS_PER_READ = 5  # physics ticks a catch-up runs before it reads the sockets again
MAX_READS_PER_PASS = 16  # rounds of reading in one pass (64 datagrams a socket each)

Clock = Callable[[], float]


class Fleet:
    """The vehicles of a FleetConfig, flying in real time on a background thread.

    >>> with Fleet(count=3, base_port=24000) as fleet:   # doctest: +SKIP
    ...     fleet.vehicles[0].state.position
    """

    def __init__(self, config: FleetConfig | None = None, **changes: Unpack[FleetChanges]) -> None:
        self.config = replace(config or FleetConfig(), **changes)
        problem = self.config.layout_problem()
        if problem:
            raise ValueError(problem)
        self.lock = threading.RLock()
        self.vehicles: list[Vehicle] = []
        self.overruns = 0  # times the scheduler fell behind by more than MAX_CATCH_UP_S
        self.ticks = 0  # physics steps run
        self.late_ticks = 0  # physics steps run late, catching up after a CPU stall
        self.skipped_seconds = 0.0  # s of physics skipped in overruns (not caught up)
        self._next_tick: float | None = None  # s (the run's clock): the next physics tick
        self._sockets: selectors.BaseSelector | None = None  # every vehicle's socket
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bound = False
        self.traffic: TrafficClock | None = None  # the vehicles' shared traffic time

    # -- lifecycle ------------------------------------------------------------------
    def start(self) -> Fleet:
        """Bind every vehicle's socket and start flying. Raises OSError if a port is taken."""
        if self._thread is not None:
            return self
        self.bind()
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name="sitl-fleet", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the scheduler and close every socket and tlog (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._sockets is not None:
            self._sockets.close()
            self._sockets = None
        for vehicle in self.vehicles:
            vehicle.link.close()  # the vehicles stay readable (state, stats) after stop
        self._bound = False
        self._next_tick = None

    def __enter__(self) -> Fleet:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()

    def bind(self) -> None:
        """Create the vehicles and bind their sockets (start() does it; the CLI calls it
        before run()). Raises OSError, with nothing left open, if a port is taken."""
        if self._bound:
            return
        self.vehicles = []
        cfg = self.config
        now, unix = time.monotonic(), time.time()
        if cfg.tlog_dir is not None:
            Path(cfg.tlog_dir).mkdir(parents=True, exist_ok=True)
        overrides = dict(cfg.params)
        script = cfg.traffic
        self.traffic = None if script is None else TrafficClock(
            script, cfg.origin, None if script.start is None else now + script.start)
        try:
            for index in range(cfg.count):
                sysid = index + 1
                tlog = None if cfg.tlog_dir is None else Path(cfg.tlog_dir) / f"vehicle{sysid}.tlog"
                link = VehicleLink(cfg.listen_port(index), cfg.destination(index), cfg.outputs,
                                   cfg.bind_host, tlog)
                self.vehicles.append(Vehicle(
                    sysid, cfg.home_of(index), link, now, unix, ParameterTable(overrides),
                    lag_tau=cfg.lag, wind=cfg.wind, battery=cfg.battery,
                    physics_hz=cfg.physics_hz,
                    uid=(0x5653_0000_0000_0000 | (cfg.base_port << 16) | sysid),
                    lock=self.lock, traffic=self.traffic))
            self._bound = True
        except OSError:
            for vehicle in self.vehicles:
                vehicle.link.close()
            self.vehicles = []
            raise

    # -- the scheduler -------------------------------------------------------------
    def run(self, clock: Clock = time.monotonic, wall: Clock = time.time) -> None:
        """The loop: `serve` at the physics rate, waiting on every socket in between.
        Runs until stop(); start() runs it on a thread, the CLI on its main thread.
        `clock` (s, monotonic) is the scheduler's only source of time; `wall` (unix s) is
        the vehicles' GNSS time (`_follow_wall`)."""
        selector = self._selector()
        self._next_tick = clock()
        while not self._stop.is_set():
            now = clock()
            self._follow_wall(now, wall())
            next_tick = self.serve(now)
            wait = next_tick - clock()
            if wait > 0:
                selector.select(timeout=wait)  # wakes on data; the next serve reads it

    def serve(self, now: float) -> float:
        """One scheduler pass at `now` (s, monotonic); returns when the next tick is due.

        Reads every datagram waiting first, then runs the physics ticks due by `now`, at
        most MAX_TICKS_PER_READ of them before reading the sockets again, then sends the
        telemetry due. So a late process (starved of CPU, or paused) sees the setpoints
        that arrived while it was late before it runs the ticks it missed, and offboard
        stays alive for every vehicle whose setpoints kept coming (a vehicle whose
        setpoints stopped still loses offboard on time). Received data is stamped `now`.
        Further behind than MAX_CATCH_UP_S, the lost time is skipped, not caught up
        (`overruns`, `skipped_seconds`)."""
        if self._next_tick is None:
            self._next_tick = now
        dt = 1.0 / self.config.physics_hz
        if now - self._next_tick > MAX_CATCH_UP_S:  # e.g. the process was stopped
            self.overruns += 1
            self.skipped_seconds += now - self._next_tick
            self._next_tick = now
        self._read_all(now)
        steps = 0
        while self._next_tick <= now:
            with self.lock:
                for _ in range(MAX_TICKS_PER_READ):
                    if self._next_tick > now:
                        break
                    for vehicle in self.vehicles:
                        self._guarded(vehicle, vehicle.step, self._next_tick)
                    self._next_tick += dt
                    steps += 1
            if self._next_tick <= now:
                self._read_all(now)  # a long catch-up: what arrived meanwhile comes first
        if steps:
            with self.lock:
                for vehicle in self.vehicles:
                    self._guarded(vehicle, vehicle.send_due, now)
            self.ticks += steps
            self.late_ticks += steps - 1
        return self._next_tick

    def _follow_wall(self, now: float, unix: float) -> None:
        """Keep every vehicle's GNSS time on the host's wall clock, as a real receiver's is
        on the world's: a virtual machine's monotonic clock stops while the machine is
        paused and its wall clock does not (a 28 s pause once put the stub's GNSS time, and
        so the agents' clocks, 28 s behind the ground station's, which then dropped every
        pose as stale). Within WALL_SLACK_S the time is left alone (no jitter from here)."""
        for vehicle in self.vehicles:
            if abs(vehicle.unix_seconds(now) - unix) > WALL_SLACK_S:
                vehicle.set_unix_at(now, unix)

    def _selector(self) -> selectors.BaseSelector:
        if self._sockets is None:
            self._sockets = selectors.DefaultSelector()
            for vehicle in self.vehicles:
                self._sockets.register(vehicle.link.sock, selectors.EVENT_READ, vehicle)
        return self._sockets

    def _read_all(self, now: float) -> None:
        """Hand every datagram waiting on any socket to its vehicle (never blocks)."""
        selector = self._selector()
        for _ in range(MAX_READS_PER_PASS):
            ready = selector.select(timeout=0)
            if not ready:
                return
            for key, _ in ready:
                vehicle = key.data
                datagrams = vehicle.link.receive()
                with self.lock:
                    for data, address in datagrams:
                        vehicle.receive(data, address, now)

    @staticmethod
    def _guarded(vehicle: Vehicle, action: Callable[[float], None], when: float) -> None:
        # A bug in one vehicle must not stop the scheduler (and every other vehicle).
        try:
            action(when)
        except Exception as error:
            vehicle.drop("tick_error", repr(error))

    def start_traffic(self, at: float | None = None) -> None:
        """Traffic time 0 is `at` (s, the scheduler's clock; default: now) from here on,
        for every vehicle: e.g. when the swarm is switched on (mission time 0)."""
        with self.lock:
            if self.traffic is not None:
                self.traffic.epoch = time.monotonic() if at is None else at

    def request_stop(self) -> None:
        """Ask a loop started with run() to end (e.g. from a signal handler)."""
        self._stop.set()


# -- fleet file ------------------------------------------------------------------------
