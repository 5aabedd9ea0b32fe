"""Many simulated vehicles in one process, driven by one scheduler thread.

`FleetConfig` says where the vehicles live (homes), how they fly (physics rate, lag,
wind, battery, parameter overrides) and where they talk (ports, extra outputs, tlogs);
`load_fleet_file` reads it from YAML (see sitl/fleet.yaml). `Fleet` runs it in real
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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import TracebackType
from typing import Any

from visswarm_fly.sitl.flight import BatteryConfig
from visswarm_fly.sitl.geodesy import GeoPoint, ned_to_geodetic
from visswarm_fly.sitl.link import Address, VehicleLink
from visswarm_fly.sitl.params import INT32, ParameterTable
from visswarm_fly.sitl.physics import WindConfig
from visswarm_fly.sitl.traffic import TRAFFIC_KEYS, TrafficClock, TrafficScript, parse_traffic
from visswarm_fly.sitl.vehicle import Vehicle

log = logging.getLogger("visswarm_fly.sitl")

DEFAULT_ORIGIN = GeoPoint(50.0764, 14.4180, 300.0)  # the mission files' default origin
DEFAULT_BASE_PORT = 14540
LISTEN_OFFSET = 40  # vehicle i listens on base + 40 + i (PX4: 14580 + i)
MAX_VEHICLES = LISTEN_OFFSET  # vehicle 41 would send into vehicle 1's listening port
MAX_CATCH_UP_S = 1.0  # further behind than this: drop the lost time instead of catching up
WALL_SLACK_S = 0.05  # s: the GNSS time follows the wall clock when further from it than this
MAX_TICKS_PER_READ = 5  # physics ticks a catch-up runs before it reads the sockets again
MAX_READS_PER_PASS = 16  # rounds of reading in one pass (64 datagrams a socket each)

Clock = Callable[[], float]


@dataclass(frozen=True)
class FleetConfig:
    """A fleet. Vehicle i (0-based) has system id i+1, listens on base_port+40+i and
    sends to 127.0.0.1:base_port+i. Its home is homes[i] if given, else `origin` moved
    i * spacing metres east."""

    count: int = 1
    base_port: int = DEFAULT_BASE_PORT
    origin: GeoPoint = DEFAULT_ORIGIN
    spacing: float = 6.0  # m
    homes: tuple[GeoPoint, ...] = ()
    physics_hz: float = 100.0
    lag: float = 0.1  # s, first-order lag between commanded and actual acceleration
    wind: WindConfig | None = None
    battery: BatteryConfig = field(default_factory=BatteryConfig)
    params: tuple[tuple[str, float], ...] = ()  # PX4 parameter overrides for every vehicle
    outputs: tuple[Address, ...] = ()  # extra destinations of every vehicle (e.g. QGC 14550)
    bind_host: str = "127.0.0.1"
    tlog_dir: Path | None = None  # one vehicle<sysid>.tlog per vehicle when set
    traffic: TrafficScript | None = None  # scripted outsiders reported as ADSB_VEHICLE

    def home_of(self, index: int) -> GeoPoint:
        if index < len(self.homes):
            return self.homes[index]
        return ned_to_geodetic(self.origin, 0.0, index * self.spacing, 0.0)

    def listen_port(self, index: int) -> int:
        return self.base_port + LISTEN_OFFSET + index

    def destination(self, index: int) -> Address:
        return ("127.0.0.1", self.base_port + index)

    def layout_problem(self) -> str | None:
        """Why these vehicles cannot share the port layout and the system ids, or None."""
        if not 1 <= self.count <= MAX_VEHICLES:
            return (f"{self.count} vehicles: the port layout holds 1..{MAX_VEHICLES} (vehicle "
                    f"{MAX_VEHICLES + 1} would send into vehicle 1's port base+{LISTEN_OFFSET})")
        if not 1024 <= self.base_port <= 65535 - LISTEN_OFFSET - (self.count - 1):
            return (f"base port {self.base_port} leaves no room for {self.count} vehicles "
                    f"(ports base..base+{LISTEN_OFFSET + self.count - 1} must be 1024..65535)")
        return None


class Fleet:
    """The vehicles of a FleetConfig, flying in real time on a background thread.

    >>> with Fleet(count=3, base_port=24000) as fleet:   # doctest: +SKIP
    ...     fleet.vehicles[0].state.position
    """

    def __init__(self, config: FleetConfig | None = None, **changes: Any) -> None:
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
def _fail(path: Path, where: str, problem: str) -> ValueError:
    from visswarm_fly.errors import InputError

    return InputError(f"{path}: {where}: {problem}")


def _number(path: Path, where: str, value: Any, minimum: float | None = None) -> float:
    from visswarm_fly.errors import quoted
    from visswarm_fly.yaml_file import MAX_MAGNITUDE

    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(path, where, f"expected a number, got {quoted(value)}")
    if isinstance(value, int) and abs(value) > MAX_MAGNITUDE:
        raise _fail(path, where, f"must be at most {MAX_MAGNITUDE:g} in size")
    number = float(value)
    if number != number or number in (float("inf"), float("-inf")):
        raise _fail(path, where, "must be finite")
    if abs(number) > MAX_MAGNITUDE:
        raise _fail(path, where, f"must be at most {MAX_MAGNITUDE:g} in size, got {number:g}")
    if minimum is not None and number < minimum:
        raise _fail(path, where, f"must be >= {minimum:g}, got {number:g}")
    return number


def _mapping(path: Path, where: str, value: Any, allowed: set[str]) -> Mapping[str, Any]:
    if not isinstance(value, dict):
        raise _fail(path, where, f"expected a mapping, got {type(value).__name__}")
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise _fail(path, f"{where}.{unknown[0]}" if where else unknown[0], "unknown key")
    return value


def _geo(path: Path, where: str, value: Any, origin: GeoPoint) -> GeoPoint:
    data = _mapping(path, where, value, {"lat", "lon", "alt", "north", "east"})
    if "lat" in data or "lon" in data:
        for key in ("lat", "lon"):
            if key not in data:
                raise _fail(path, f"{where}.{key}", "missing")
        lat = _number(path, f"{where}.lat", data["lat"])
        lon = _number(path, f"{where}.lon", data["lon"])
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise _fail(path, where, "lat must be in [-90, 90] and lon in [-180, 180]")
        alt = _number(path, f"{where}.alt", data.get("alt", origin.alt))
        return GeoPoint(lat, lon, alt)
    north = _number(path, f"{where}.north", data.get("north", 0.0))
    east = _number(path, f"{where}.east", data.get("east", 0.0))
    point = ned_to_geodetic(origin, north, east, 0.0)
    return replace(point, alt=_number(path, f"{where}.alt", data.get("alt", origin.alt)))


def parse_fleet(data: Any, path: Path) -> FleetConfig:
    """A FleetConfig from parsed YAML; InputError("FILE: FIELD: PROBLEM") if it is bad."""
    if data is None:
        data = {}
    top = _mapping(path, "", data, {"count", "origin", "spacing", "homes", "physics_hz", "lag",
                                    "wind", "battery", "params", "outputs", *TRAFFIC_KEYS})
    cfg = FleetConfig()
    changes: dict[str, Any] = {}
    origin = cfg.origin
    if "origin" in top:
        origin = _geo(path, "origin", top["origin"], cfg.origin)
        changes["origin"] = origin
    if "count" in top:
        count = _number(path, "count", top["count"], 1)
        if count != int(count):
            raise _fail(path, "count", "must be a whole number")
        if count > MAX_VEHICLES:
            raise _fail(path, "count", f"must be <= {MAX_VEHICLES} (the port layout), got "
                        f"{count:g}")
        changes["count"] = int(count)
    if "spacing" in top:
        changes["spacing"] = _number(path, "spacing", top["spacing"], 0.0)
    if "physics_hz" in top:
        changes["physics_hz"] = _number(path, "physics_hz", top["physics_hz"], 100.0)
    if "lag" in top:
        changes["lag"] = _number(path, "lag", top["lag"], 0.0)
    if top.get("homes") is not None:
        if not isinstance(top["homes"], list):
            raise _fail(path, "homes", "expected a list")
        if len(top["homes"]) > MAX_VEHICLES:
            raise _fail(path, "homes", f"at most {MAX_VEHICLES} homes (the port layout), got "
                        f"{len(top['homes'])}")
        changes["homes"] = tuple(
            _geo(path, f"homes[{i}]", h, origin) for i, h in enumerate(top["homes"])
        )
        changes.setdefault("count", max(1, len(changes["homes"])))
    if top.get("wind") is not None:
        wind = _mapping(path, "wind", top["wind"], {"steady", "gust_std", "gust_tau", "seed"})
        steady = wind.get("steady", [0.0, 0.0, 0.0])
        if not isinstance(steady, list) or len(steady) != 3:
            raise _fail(path, "wind.steady", "expected [north, east, down] in m/s^2")
        changes["wind"] = WindConfig(
            steady=tuple(_number(path, f"wind.steady[{i}]", s) for i, s in enumerate(steady)),  # type: ignore[arg-type]
            gust_std=_number(path, "wind.gust_std", wind.get("gust_std", 0.0), 0.0),
            gust_tau=_number(path, "wind.gust_tau", wind.get("gust_tau", 2.0), 0.01),
            seed=int(_number(path, "wind.seed", wind.get("seed", 0))))
    if top.get("battery") is not None:
        bat = _mapping(path, "battery", top["battery"], {"cells", "endurance", "capacity_mah"})
        changes["battery"] = BatteryConfig(
            cells=int(_number(path, "battery.cells", bat.get("cells", 4), 1)),
            endurance_s=_number(path, "battery.endurance", bat.get("endurance", 1200.0), 1.0),
            capacity_mah=_number(path, "battery.capacity_mah", bat.get("capacity_mah", 5000.0),
                                 1.0))
    if top.get("params") is not None:
        params = _mapping(path, "params", top["params"], set(ParameterTable().names()))
        checked = ParameterTable()
        pairs = []
        for name, value in params.items():
            number = _number(path, f"params.{name}", value)
            spec = checked.spec(name)
            if spec.kind == INT32 and (isinstance(value, bool) or not isinstance(value, int)):
                problem = f"PX4 gives it an integer type (INT32): a whole number, got {value!r}"
                raise _fail(path, f"params.{name}", problem)
            if not checked.set(name, number):
                raise _fail(path, f"params.{name}",
                            f"must be in [{spec.minimum:g}, {spec.maximum:g}]")
            pairs.append((str(name), number))
        changes["params"] = tuple(pairs)
    if top.get("outputs") is not None:
        if not isinstance(top["outputs"], list):
            raise _fail(path, "outputs", "expected a list of 'host:port'")
        changes["outputs"] = tuple(
            parse_address(str(o), path, f"outputs[{i}]") for i, o in enumerate(top["outputs"])
        )
    count = changes.get("count", cfg.count)
    changes["traffic"] = parse_traffic(str(path), top, min(int(count), MAX_VEHICLES))
    return replace(cfg, **changes)


def parse_address(text: str, path: Path | str, where: str) -> Address:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise _fail(Path(path), where, f"expected host:port, got {text[:60]!r}")
    return host, int(port)


def load_fleet_file(path: str | Path) -> FleetConfig:
    """Read a fleet YAML file (see sitl/fleet.yaml); InputError names file and field."""
    from visswarm_fly.yaml_file import load_yaml

    file = Path(path)
    config = parse_fleet(load_yaml(file), file)  # bounded: size, UTF-8, depth, aliases
    problem = config.layout_problem()
    if problem:
        raise _fail(file, "count", problem)
    return config
