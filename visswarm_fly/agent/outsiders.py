"""Outsiders heard over ADS-B: aircraft not of the swarm, from the autopilot's ADSB_VEHICLE.

PX4 forwards every report of its ADS-B receiver as MAVLink ADSB_VEHICLE; MAVSDK's
Transponder plugin hands each to `agent.vehicle.Vehicle` (`AdsbVehicle`: ICAO address,
lat/lon deg, altitude m AMSL, course over ground deg clockwise from north, horizontal
and vertical speed m/s, time since last communication s). `OutsiderTable` keeps the
latest report of each aircraft as an `Outsider`:

- position: local ENU about the mission origin (m), through the same geodesy as every
  peer's and the vehicle's own position (`fadar.geodesy.geodetic_to_enu`);
- velocity: ENU m/s from course and speeds (east = h sin χ, north = h cos χ, up = v);
- stamp: when the report was taken, monotonic s: its receipt minus its `tslc`.

Rules:
- **Never a peer.** A report whose ICAO address is a swarm agent's id is ignored and
  counted (`ignored_swarm`): the swarm's own vehicles are drawn from their shared poses
  only, so an ADS-B Out on a swarm vehicle (or a stub scripted wrongly) cannot put a
  ghost of a peer in the picture.
- **Invalid reports** (a non-finite or out-of-range coordinate, speed or altitude) are
  ignored and counted (`ignored_invalid`).
- **Stale ones go.** An outsider whose newest report (its stamp) is older than `stale_after`
  (default `STALE_AFTER` = 3 s: six missed reports at ADS-B Out's 2 Hz, several at a
  receiver's 1 Hz) is dropped; a later report brings it back as new.
- **Latency compensation** as for peers (`fadar.compensation.compensate`): drawn at
  position + velocity x age, the age counted from the report's stamp, and not at all
  beyond the horizon given (`drawn_outsiders`).

Every change is an `OutsiderChange` ("heard": first report, or back after going stale;
"gone": stale) for the agent's log (`outsider` events). Pure but for the lock: times
are passed in (s, one monotonic clock). The vehicle calls `offer` on MAVSDK's thread
and `current` on the control loop's.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Literal, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.fadar.compensation import compensate
from visswarm_fly.fadar.geodesy import geodetic_to_enu
from visswarm_fly.mission.schema import Origin

Vec3 = tuple[float, float, float]
STALE_AFTER = 3.0  # s: an outsider without a report for this long is dropped
MAX_OUTSIDERS = 256  # aircraft kept at once (a busy receiver near an airport: the nearest)
MAX_SPEED = 400.0  # m/s: a faster report is invalid (ADS-B's airborne velocity is subsonic)


class AdsbReport(NamedTuple):
    """One ADSB_VEHICLE as MAVSDK gives it (`mavsdk.plugins.transponder.AdsbVehicle`)."""

    icao_address: int
    latitude_deg: float
    longitude_deg: float
    absolute_altitude_m: float
    heading_deg: float  # course over ground, clockwise from north
    horizontal_velocity_m_s: float
    vertical_velocity_m_s: float  # up
    tslc_s: int = 0  # s since the receiver last heard the aircraft
    emitter_type: int = 0
    callsign: str = ""


class _AdsbLike(Protocol):
    icao_address: int
    latitude_deg: float
    longitude_deg: float
    absolute_altitude_m: float
    heading_deg: float
    horizontal_velocity_m_s: float
    vertical_velocity_m_s: float
    tslc_s: int
    emitter_type: int
    callsign: str


def report_of(v: _AdsbLike) -> AdsbReport:
    """MAVSDK's `AdsbVehicle` as an `AdsbReport` (its emitter type as its number)."""
    return AdsbReport(int(v.icao_address), float(v.latitude_deg), float(v.longitude_deg),
                      float(v.absolute_altitude_m), float(v.heading_deg),
                      float(v.horizontal_velocity_m_s), float(v.vertical_velocity_m_s),
                      int(v.tslc_s), int(v.emitter_type), str(v.callsign))


@dataclass(frozen=True)
class Outsider:
    """An aircraft not of the swarm, as last reported: `position` ENU m about the mission
    origin at `stamp`, `velocity` ENU m/s; `stamp` and `received` monotonic s."""

    id: int
    position: Vec3
    velocity: Vec3
    stamp: float
    received: float
    emitter_type: int = 0
    callsign: str = ""


@dataclass(frozen=True)
class OutsiderChange:
    """An outsider `heard` (first, or again after going stale) or `gone` (stale) at `at`
    (monotonic s); `outsider` its report then (for `gone`: its last one)."""

    what: Literal["heard", "gone"]
    outsider: Outsider
    at: float

    def fields(self) -> dict[str, object]:
        """The `outsider` log event's fields."""
        o = self.outsider
        return {"what": self.what, "id": o.id, "position": list(o.position),
                "velocity": list(o.velocity), "age": self.at - o.stamp,
                "callsign": o.callsign, "emitter_type": o.emitter_type}


def velocity_enu(heading_deg: float, horizontal: float, vertical: float) -> Vec3:
    """ENU velocity (m/s) of a course over ground (deg clockwise from north), a horizontal
    speed and a vertical speed (m/s, up)."""
    chi = math.radians(heading_deg)
    return (horizontal * math.sin(chi), horizontal * math.cos(chi), vertical)


def _valid(r: AdsbReport) -> bool:
    numbers = (r.latitude_deg, r.longitude_deg, r.absolute_altitude_m, r.heading_deg,
               r.horizontal_velocity_m_s, r.vertical_velocity_m_s)
    return (
        all(math.isfinite(x) for x in numbers)
        and -90.0 <= r.latitude_deg <= 90.0
        and -180.0 <= r.longitude_deg <= 180.0
        and abs(r.absolute_altitude_m) < 1e5
        and 0.0 <= r.horizontal_velocity_m_s <= MAX_SPEED
        and abs(r.vertical_velocity_m_s) <= MAX_SPEED
        and r.tslc_s >= 0
        and r.icao_address > 0
    )


class OutsiderTable:
    """The outsiders heard, by id. `offer` each report, `current` each control tick."""

    def __init__(
        self, origin: Origin, swarm_ids: Collection[int] = (), stale_after: float = STALE_AFTER
    ) -> None:
        self.origin = origin
        self.swarm_ids = frozenset(int(i) for i in swarm_ids)
        self.stale_after = stale_after
        self.ignored_swarm = 0  # reports with a swarm agent's id
        self.ignored_invalid = 0  # reports with an impossible or missing field
        self.ignored_full = 0  # reports of a new aircraft while MAX_OUTSIDERS are kept
        self.ignored_stale = 0  # reports already older than `stale_after` (their tslc)
        self.reports = 0  # reports taken
        self._by_id: dict[int, Outsider] = {}
        self._changes: list[OutsiderChange] = []
        self._lock = threading.Lock()  # offer: MAVSDK's thread; current: the loop's
        # Called with each change as it happens (e.g. the agent's log); must be quick.
        self.on_change: Callable[[OutsiderChange], object] | None = None

    def offer(self, report: AdsbReport, now: float) -> Outsider | None:
        """Take one report received at `now` (monotonic s); None when it is ignored."""
        if int(report.icao_address) in self.swarm_ids:
            self.ignored_swarm += 1
            return None
        if not _valid(report):
            self.ignored_invalid += 1
            return None
        enu = geodetic_to_enu(report.latitude_deg, report.longitude_deg,
                              report.absolute_altitude_m, self.origin).reshape(3)
        outsider = Outsider(
            id=int(report.icao_address),
            position=(float(enu[0]), float(enu[1]), float(enu[2])),
            velocity=velocity_enu(report.heading_deg, report.horizontal_velocity_m_s,
                                  report.vertical_velocity_m_s),
            stamp=now - float(report.tslc_s),
            received=now,
            emitter_type=int(report.emitter_type),
            callsign=report.callsign[:8],
        )
        if now - outsider.stamp > self.stale_after:
            self.ignored_stale += 1
            return None
        with self._lock:
            self._expire(now)
            known = outsider.id in self._by_id
            if not known and len(self._by_id) >= MAX_OUTSIDERS:
                self.ignored_full += 1
                return None
            previous = self._by_id.get(outsider.id)
            if previous is not None and outsider.stamp < previous.stamp:
                return previous  # an older report arriving late changes nothing
            self._by_id[outsider.id] = outsider
            self.reports += 1
            if not known:
                self._note(OutsiderChange("heard", outsider, now))
        return outsider

    def current(self, now: float) -> tuple[Outsider, ...]:
        """The outsiders not stale at `now` (monotonic s), by id."""
        with self._lock:
            self._expire(now)
            return tuple(self._by_id[k] for k in sorted(self._by_id))

    def changes(self) -> list[OutsiderChange]:
        """The changes since the last call, oldest first."""
        with self._lock:
            out, self._changes = self._changes, []
        return out

    def _expire(self, now: float) -> None:
        for key in [k for k, o in self._by_id.items() if now - o.stamp > self.stale_after]:
            self._note(OutsiderChange("gone", self._by_id.pop(key), now))

    def _note(self, change: OutsiderChange) -> None:
        self._changes.append(change)
        if self.on_change is not None:
            self.on_change(change)


class DrawnOutsiders(NamedTuple):
    """Outsiders where the controller draws them at one instant."""

    ids: tuple[int, ...]
    positions: NDArray[np.float64]  # (M, 3) ENU m, latency-compensated
    ages: NDArray[np.float64]  # (M,) s since each report was taken
    beyond: tuple[int, ...]  # ids left out: older than the horizon


def drawn_outsiders(
    outsiders: Collection[Outsider], now: float, horizon: float = STALE_AFTER
) -> DrawnOutsiders:
    """Each outsider at `now` (monotonic s), moved by velocity x age as a peer is
    (`fadar.compensation.compensate`); older than `horizon` s: left out."""
    rows = list(outsiders)
    c = compensate([o.position for o in rows], [o.velocity for o in rows],
                   [o.stamp for o in rows], now, horizon)
    ids = [o.id for o in rows]
    return DrawnOutsiders(
        ids=tuple(i for i, k in zip(ids, c.kept, strict=True) if k),
        positions=c.positions[c.kept],
        ages=c.ages[c.kept],
        beyond=tuple(i for i, k in zip(ids, c.kept, strict=True) if not k),
    )


__all__ = [
    "STALE_AFTER",
    "AdsbReport",
    "DrawnOutsiders",
    "Outsider",
    "OutsiderChange",
    "OutsiderTable",
    "drawn_outsiders",
    "report_of",
    "velocity_enu",
]
