"""A SITL fleet's configuration (`FleetConfig`: homes, physics, ports, outputs, traffic)
and its YAML file (`load_fleet_file`, see sitl/fleet.yaml): one line naming the file, the
field and the problem for a bad one. Homes WGS-84 (deg, m AMSL); spacing in m east.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TypedDict

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.sitl.flight import BatteryConfig
from visswarm_fly.sitl.geodesy import GeoPoint, ned_to_geodetic
from visswarm_fly.sitl.link import Address
from visswarm_fly.sitl.params import INT32, ParameterTable
from visswarm_fly.sitl.physics import WindConfig
from visswarm_fly.sitl.traffic import TRAFFIC_KEYS, TrafficScript, parse_traffic
from visswarm_fly.yaml_file import MAX_MAGNITUDE, load_yaml

DEFAULT_ORIGIN = GeoPoint(50.0764, 14.4180, 300.0)  # the mission files' default origin
DEFAULT_BASE_PORT = 14540
LISTEN_OFFSET = 40  # vehicle i listens on base + 40 + i (PX4: 14580 + i)
MAX_VEHICLES = LISTEN_OFFSET  # vehicle 41 would send into vehicle 1's listening port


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


class FleetChanges(TypedDict, total=False):
    """Values of `FleetConfig` fields to change (units there), each optional."""

    count: int
    base_port: int
    origin: GeoPoint
    spacing: float
    homes: tuple[GeoPoint, ...]
    physics_hz: float
    lag: float
    wind: WindConfig | None
    battery: BatteryConfig
    params: tuple[tuple[str, float], ...]
    outputs: tuple[Address, ...]
    bind_host: str
    tlog_dir: Path | None
    traffic: TrafficScript | None


def _fail(path: Path, where: str, problem: str) -> ValueError:
    return InputError(f"{path}: {where}: {problem}")


def _number(path: Path, where: str, value: object, minimum: float | None = None) -> float:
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


def _mapping(path: Path, where: str, value: object, allowed: set[str]) -> Mapping[str, object]:
    if not isinstance(value, dict):
        raise _fail(path, where, f"expected a mapping, got {type(value).__name__}")
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise _fail(path, f"{where}.{unknown[0]}" if where else unknown[0], "unknown key")
    return value


def _geo(path: Path, where: str, value: object, origin: GeoPoint) -> GeoPoint:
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


def parse_fleet(data: object, path: Path) -> FleetConfig:
    """A FleetConfig from parsed YAML; InputError("FILE: FIELD: PROBLEM") if it is bad."""
    if data is None:
        data = {}
    top = _mapping(path, "", data, {"count", "origin", "spacing", "homes", "physics_hz", "lag",
                                    "wind", "battery", "params", "outputs", *TRAFFIC_KEYS})
    cfg = FleetConfig()
    changes: FleetChanges = {}  # the fields the file gives
    count_given: int | None = None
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
        count_given = int(count)
        changes["count"] = count_given
    if "spacing" in top:
        changes["spacing"] = _number(path, "spacing", top["spacing"], 0.0)
    if "physics_hz" in top:
        changes["physics_hz"] = _number(path, "physics_hz", top["physics_hz"], 100.0)
    if "lag" in top:
        changes["lag"] = _number(path, "lag", top["lag"], 0.0)
    homes_given = top.get("homes")
    if homes_given is not None:
        if not isinstance(homes_given, list):
            raise _fail(path, "homes", "expected a list")
        if len(homes_given) > MAX_VEHICLES:
            raise _fail(path, "homes", f"at most {MAX_VEHICLES} homes (the port layout), got "
                        f"{len(homes_given)}")
        homes = tuple(_geo(path, f"homes[{i}]", h, origin) for i, h in enumerate(homes_given))
        changes["homes"] = homes
        if count_given is None:
            count_given = max(1, len(homes))
            changes["count"] = count_given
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
        pairs: list[tuple[str, float]] = []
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
    outputs = top.get("outputs")
    if outputs is not None:
        if not isinstance(outputs, list):
            raise _fail(path, "outputs", "expected a list of 'host:port'")
        changes["outputs"] = tuple(
            parse_address(str(o), path, f"outputs[{i}]") for i, o in enumerate(outputs)
        )
    count_in_force = count_given if count_given is not None else cfg.count
    changes["traffic"] = parse_traffic(str(path), top, min(count_in_force, MAX_VEHICLES))
    return replace(cfg, **changes)


def parse_address(text: str, path: Path | str, where: str) -> Address:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise _fail(Path(path), where, f"expected host:port, got {text[:60]!r}")
    return host, int(port)


def load_fleet_file(path: str | Path) -> FleetConfig:
    """Read a fleet YAML file (see sitl/fleet.yaml); InputError names file and field."""
    file = Path(path)
    config = parse_fleet(load_yaml(file), file)  # bounded: size, UTF-8, depth, aliases
    problem = config.layout_problem()
    if problem:
        raise _fail(file, "count", problem)
    return config
