"""The autopilot's telemetry as one locked snapshot (MAVSDK 4's Telemetry plugin).

MAVSDK's callbacks run on its own thread and only update the snapshot under a lock, which
is never held across a MAVSDK call. Positions in ENU about the mission origin (m), velocity
ENU (m/s), heading ψ counter-clockwise from east (rad); `*_stamp` are `time.monotonic()` s.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TypedDict, Unpack

import numpy as np

from visswarm_fly.agent.mavsdk_calls import VehicleError, guarded
from visswarm_fly.agent.outsiders import Outsider, OutsiderTable, report_of
from visswarm_fly.core.frames import ned_to_enu, yaw_to_heading
from visswarm_fly.fadar.geodesy import geodetic_to_enu
from visswarm_fly.mission.schema import Origin

if TYPE_CHECKING:  # MAVSDK itself is imported at connection (start-up cost)
    from mavsdk import System
    from mavsdk.plugins.telemetry import FlightMode, Position, PositionVelocityNed, Telemetry
    from mavsdk.plugins.transponder import Transponder

POSITION_RATE = 30.0  # Hz asked of GLOBAL_POSITION_INT: position, velocity, heading
LOCAL_RATE = 5.0  # Hz asked of LOCAL_POSITION_NED: only goto/hold targets need it
GPS_RATE = 2.0  # Hz asked of GPS_RAW_INT: only its fix type is read (PX4 streams 10 Hz)
OFF = -1.0  # a MAVSDK rate < 0 stops the stream (MAV_CMD_SET_MESSAGE_INTERVAL -1)
# The telemetry rates the agent asks for, by MAVSDK setter: the streams it reads at the
# rates it needs, and the attitude streams it never reads (ATTITUDE, ATTITUDE_QUATERNION:
# PX4 streams each at 50 Hz or more on an onboard link; the heading comes from
# GLOBAL_POSITION_INT) stopped, so MAVSDK's threads parse less.
TELEMETRY_RATES: tuple[tuple[str, float], ...] = (
    ("set_rate_position", POSITION_RATE),
    ("set_rate_position_velocity_ned", LOCAL_RATE),
    ("set_rate_gps_info", GPS_RATE),
    ("set_rate_attitude_euler", OFF),
    ("set_rate_attitude_quaternion", OFF),
)


@dataclass(frozen=True)
class VehicleSnapshot:
    """The latest telemetry; `*_stamp` are `time.monotonic()` s at receipt (None: never)."""

    connected: bool = False
    telemetry_stamp: float | None = None  # the last telemetry of any kind
    position_stamp: float | None = None
    position: np.ndarray | None = None  # ENU about the mission origin, m
    lat: float = math.nan
    lon: float = math.nan
    alt: float = math.nan  # m AMSL
    relative_alt: float = math.nan  # m above home
    velocity_stamp: float | None = None
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # ENU m/s
    velocity_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    local_ned: np.ndarray | None = None  # the autopilot's own local frame, m
    local_enu: np.ndarray | None = None  # `position` when `local_ned` came (the same instant)
    heading: float = 0.0  # ENU ψ, rad
    armed: bool = False
    in_air: bool = False
    flight_mode: str = "UNKNOWN"
    battery: float | None = None  # % remaining
    fix_type: int = 0
    global_ok: bool = False
    home_ok: bool = False
    # Aircraft not of the swarm heard over ADS-B, stale ones dropped (`agent.outsiders`).
    outsiders: tuple[Outsider, ...] = ()


class SnapshotFields(TypedDict, total=False):
    """The `VehicleSnapshot` fields the telemetry has set so far (all but `outsiders`)."""

    connected: bool
    telemetry_stamp: float | None
    position_stamp: float | None
    position: np.ndarray | None
    lat: float
    lon: float
    alt: float
    relative_alt: float
    velocity_stamp: float | None
    velocity: np.ndarray
    velocity_ned: tuple[float, float, float]
    local_ned: np.ndarray | None
    local_enu: np.ndarray | None
    heading: float
    armed: bool
    in_air: bool
    flight_mode: str
    battery: float | None
    fix_type: int
    global_ok: bool
    home_ok: bool


def _mode_name(mode: FlightMode | int) -> str:
    """MAVSDK's flight mode (telemetry.FlightMode, or its number) as its name: "OFFBOARD"."""
    from mavsdk.plugins.telemetry import FlightMode

    try:
        return FlightMode(int(mode)).name
    except (TypeError, ValueError):
        return str(mode)


class VehicleTelemetry:
    """The latest telemetry of one vehicle; `subscribe` once connected, `snapshot` any time."""

    def __init__(self, origin: Origin, swarm_ids: Collection[int] = ()) -> None:
        self.origin = origin
        self._lock = threading.Lock()
        self._state: SnapshotFields = {}
        self._plugin: Telemetry | None = None  # MAVSDK's Telemetry plugin, once subscribed
        # ADSB_VEHICLE reports (MAVSDK's thread) -> outsiders; a swarm id's are ignored.
        # `outsiders.on_change` is told each heard / gone (the agent's `outsider` events).
        self.outsiders = OutsiderTable(origin, swarm_ids)
        # Called on MAVSDK's thread after each new position (must only hand over, e.g.
        # `loop.call_soon_threadsafe`): lets the pose publisher send fresh fixes.
        self.on_position: Callable[[], object] | None = None
        # Called on MAVSDK's thread with each SYSTEM_TIME's unix time (µs): the agent's
        # clock synchronisation (`agent.clock.SwarmClock.on_autopilot_time`).
        self.on_unix_time: Callable[[int], object] | None = None

    def mark_connected(self) -> None:
        with self._lock:
            self._state["connected"] = True

    def set(self, **values: Unpack[SnapshotFields]) -> None:
        values["telemetry_stamp"] = time.monotonic()  # any message: the link is alive
        with self._lock:
            self._state.update(values)

    def subscribe(
        self, telemetry: Telemetry, system: System, transponder: Transponder | None
    ) -> None:
        """Telemetry, with as few Python callbacks as the loop needs (each costs CPU).

        GLOBAL_POSITION_INT (30 Hz, requested) carries position, velocity and heading: one
        callback (`subscribe_position`) reads the other two from MAVSDK's cache (its
        getters, same message), instead of three callbacks for one message.
        LOCAL_POSITION_NED only places goto/hold targets in the autopilot's local frame, so
        it is asked at 5 Hz; its callback pairs it with the position of that instant (the
        two frames are fixed to each other, so the pair stays valid between callbacks).
        GPS_RAW_INT (the fix type) at 2 Hz; the attitude streams, which the agent never
        reads, off (`TELEMETRY_RATES`).
        """
        self._plugin = t = telemetry
        t.subscribe_position(lambda p, _u: self._on_position(p))
        t.subscribe_position_velocity_ned(lambda pv, _u: self._on_local_ned(pv))
        t.subscribe_armed(lambda a, _u: self.set(armed=bool(a)))
        t.subscribe_in_air(lambda a, _u: self.set(in_air=bool(a)))
        t.subscribe_flight_mode(
            lambda m, _u: self.set(flight_mode=_mode_name(m))
        )
        t.subscribe_battery(lambda b, _u: self.set(battery=_finite_or_none(b.remaining_percent)))
        t.subscribe_gps_info(lambda g, _u: self.set(fix_type=int(g.fix_type)))
        t.subscribe_health(
            lambda h, _u: self.set(
                global_ok=bool(h.is_global_position_ok), home_ok=bool(h.is_home_position_ok)
            )
        )
        t.subscribe_unix_epoch_time(lambda us, _u: self._on_unix_time(int(us)))
        if transponder is not None:  # at the rate PX4 forwards them (not asked)
            transponder.subscribe_transponder(
                lambda v, _u: self.outsiders.offer(report_of(v), time.monotonic())
            )
        system.subscribe_is_connected(lambda c, _u: self.set(connected=bool(c)))
        for setter, rate in TELEMETRY_RATES:
            # An autopilot may refuse a rate; its default rate still flows.
            with contextlib.suppress(VehicleError):
                guarded(f"telemetry rate {setter}", getattr(t, setter), rate)

    def _on_position(self, p: Position) -> None:
        lat, lon, alt = p.latitude_deg, p.longitude_deg, p.absolute_altitude_m
        enu = None
        if all(math.isfinite(x) for x in (lat, lon, alt)):
            enu = geodetic_to_enu(lat, lon, alt, self.origin).reshape(3)
        now = time.monotonic()
        plugin = self._plugin
        if plugin is None:  # not subscribed: no cache to read
            return
        try:  # the same GLOBAL_POSITION_INT's velocity and heading, from MAVSDK's cache
            v = plugin.velocity_ned()
            yaw_deg = float(plugin.heading().heading_deg)
        except Exception:  # a plugin closing under us: drop this sample
            return
        ned = (float(v.north_m_s), float(v.east_m_s), float(v.down_m_s))
        heading = yaw_to_heading(math.radians(yaw_deg))
        self.set(
            position_stamp=now,
            position=enu,
            lat=lat,
            lon=lon,
            alt=alt,
            relative_alt=p.relative_altitude_m,
            velocity_stamp=now,
            velocity=ned_to_enu(ned),
            velocity_ned=ned,
            heading=heading,
        )
        if self.on_position is not None:
            self.on_position()

    def _on_local_ned(self, pv: PositionVelocityNed) -> None:
        local = np.array([pv.position.north_m, pv.position.east_m, pv.position.down_m])
        with self._lock:
            self._state.update({
                "local_ned": local, "local_enu": self._state.get("position"),
                "telemetry_stamp": time.monotonic(),
            })

    def _on_unix_time(self, time_unix_usec: int) -> None:
        if self.on_unix_time is not None:
            self.on_unix_time(time_unix_usec)

    def snapshot(self) -> VehicleSnapshot:
        outsiders = self.outsiders.current(time.monotonic())
        with self._lock:
            return VehicleSnapshot(**self._state, outsiders=outsiders)


def _finite_or_none(value: float) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


__all__ = ["TELEMETRY_RATES", "SnapshotFields", "VehicleSnapshot", "VehicleTelemetry"]
