"""Scripted traffic: outsiders the stub's vehicles report as MAVLink ADSB_VEHICLE.

PX4 forwards the reports of an ADS-B receiver (a transponder such as a uAvionix ping on
its serial port) to MAVLink as ADSB_VEHICLE, one message per report. The stub does the
same for scripted outsiders (`core.obstacles.Traffic`: a sphere moving linearly along
`[t, x, y, z]` points, local ENU m about `TrafficScript.origin`, present only from its
first time to its last): every vehicle's link reports every present outsider at
`rate_hz` (default `ADSB_RATE_HZ` = 2 Hz per aircraft: an ADS-B Out transponder
broadcasts its airborne position twice a second, and receivers pass each one on).

Traffic time: t = 0 is `start` s after the fleet starts (`FleetConfig.traffic`), or the
moment `Fleet.start_traffic()` is called (a tool or a test that knows when the swarm
is switched on). The report of an outsider at traffic time t:

- `ICAO_address` = the outsider's id (24-bit ICAO addresses: at most 0xFFFFFF);
- `lat`, `lon` (degE7) and `altitude` (mm AMSL, `ADSB_ALTITUDE_TYPE_GEOMETRIC`) of its
  centre, through the stub's own geodesy (`sitl.geodesy`, as GLOBAL_POSITION_INT);
- `heading` (course over ground, cdeg clockwise from north, 0..35999), `hor_velocity`
  (cm/s) and `ver_velocity` (cm/s, positive up) of the path's segment at t;
- `flags`: coordinates, altitude, heading, horizontal and vertical velocity and callsign
  valid, and SIMULATED; `emitter_type` `ADSB_EMITTER_TYPE_UAV`; `callsign` "OUT<id>"
  (8 characters at most); `tslc` 0 (the report is fresh); `squawk` 0 (not valid).
Pure but for the MAVLink encoder it is given; times in s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.errors import InputError
from visswarm_fly.sitl.geodesy import GeoPoint, ned_to_lat_lon_alt

if TYPE_CHECKING:  # not imported at run time: core.obstacles compiles kernels (numba)
    from visswarm_fly.core.obstacles import Traffic

Vec3 = tuple[float, float, float]

ADSB_RATE_HZ = 2.0  # reports per outsider per second (ADS-B Out's airborne position rate)
MIN_RATE_HZ = 0.1
MAX_RATE_HZ = 10.0
MAX_ICAO = 0xFFFFFF  # ICAO addresses are 24 bits
ADSB_FLAGS = (
    mavlink.ADSB_FLAGS_VALID_COORDS
    | mavlink.ADSB_FLAGS_VALID_ALTITUDE
    | mavlink.ADSB_FLAGS_VALID_HEADING
    | mavlink.ADSB_FLAGS_VALID_VELOCITY
    | mavlink.ADSB_FLAGS_VALID_CALLSIGN
    | mavlink.ADSB_FLAGS_VERTICAL_VELOCITY_VALID
    | mavlink.ADSB_FLAGS_SIMULATED
)
EMITTER_TYPE = mavlink.ADSB_EMITTER_TYPE_UAV
ADSB_VEHICLE = mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE
TRAFFIC_KEYS = ("traffic", "traffic_start", "traffic_rate")  # the fleet file's keys


@dataclass(frozen=True)
class TrafficScript:
    """The fleet's scripted outsiders. `origin`: the geodetic point of their ENU frame
    (None: the fleet's `origin`); `start`: s after the fleet starts at which traffic time
    is 0 (None: when `Fleet.start_traffic()` is called, e.g. on SIGUSR1; no report until
    then); `rate_hz`: ADSB_VEHICLE reports per outsider per second on every vehicle."""

    traffic: tuple[Traffic, ...] = ()
    origin: GeoPoint | None = None
    start: float | None = 0.0
    rate_hz: float = ADSB_RATE_HZ


class TrafficClock:
    """When traffic time 0 is on the fleet's monotonic clock, shared by every vehicle."""

    def __init__(self, script: TrafficScript, origin: GeoPoint, epoch: float | None) -> None:
        self.script = script
        self.origin = script.origin or origin
        self.epoch = epoch  # s (monotonic) of traffic time 0; None: not started yet

    def time_at(self, now: float) -> float | None:
        """Traffic time (s) at `now` (s, the fleet's monotonic clock); None before it starts."""
        return None if self.epoch is None else now - self.epoch

    def reports(self, mav: mavlink.MAVLink, now: float) -> list[mavlink.MAVLink_message]:
        """One ADSB_VEHICLE for every outsider present at `now`, in the script's order
        (none before traffic time starts)."""
        t = self.time_at(now)
        if t is None:
            return []
        out = []
        for outsider in self.script.traffic:
            msg = adsb_report(mav, outsider, t, self.origin)
            if msg is not None:
                out.append(msg)
        return out


def parse_traffic(path: str, data: Mapping[str, object], count: int) -> TrafficScript | None:
    """The fleet file's `traffic` (the mission's `world.traffic` schema), `traffic_start`
    (s, >= 0) and `traffic_rate` (Hz, MIN_RATE_HZ..MAX_RATE_HZ) keys, for vehicles 1..`count`
    (no outsider may have a vehicle's id); None when the file has no traffic."""
    from visswarm_fly.mission.fields import Section
    from visswarm_fly.mission.world import read_world

    s = Section(path, "", {k: data[k] for k in TRAFFIC_KEYS if k in data})
    start = s.number("traffic_start", 0.0, minimum=0.0)
    rate = s.number("traffic_rate", ADSB_RATE_HZ, minimum=MIN_RATE_HZ, maximum=MAX_RATE_HZ)
    raw = s.raw("traffic", None)
    if raw is None:
        return None
    traffic = read_world(Section(path, "", {"traffic": raw}), count).traffic
    return script_of(traffic, path, start=start, rate_hz=rate)


def script_of(
    traffic: Sequence[Traffic], source: str, origin: GeoPoint | None = None,
    start: float | None = 0.0, rate_hz: float = ADSB_RATE_HZ,
) -> TrafficScript:
    """A script of `traffic`; InputError ("SOURCE: traffic[k].id: ...") for an id that is
    no ICAO address (above MAX_ICAO)."""
    for k, outsider in enumerate(traffic):
        if outsider.id > MAX_ICAO:
            raise InputError(f"{source}: traffic[{k}].id: must be at most {MAX_ICAO} (a 24-bit "
                             f"ICAO address, the ADS-B report's id), got {outsider.id}")
    return TrafficScript(tuple(traffic), origin, start, rate_hz)


def velocity_at(outsider: Traffic, t: float) -> Vec3:
    """The outsider's velocity (ENU m/s) at traffic time `t`: its path's segment's, the
    last segment's at its last time; zero for a path of one point."""
    path = outsider.path
    for k in range(1, len(path)):
        if t <= path[k][0] or k == len(path) - 1:
            a, b = path[k - 1], path[k]
            dt = b[0] - a[0]
            return ((b[1] - a[1]) / dt, (b[2] - a[2]) / dt, (b[3] - a[3]) / dt)
    return (0.0, 0.0, 0.0)


def adsb_report(
    mav: mavlink.MAVLink, outsider: Traffic, t: float, origin: GeoPoint
) -> mavlink.MAVLink_message | None:
    """ADSB_VEHICLE of `outsider` at traffic time `t` (s), its ENU frame about `origin`;
    None when it is not in the world at `t`."""
    where = outsider.position(t)
    if where is None:
        return None
    x, y, z = where
    ve, vn, vu = velocity_at(outsider, t)
    lat, lon, alt = ned_to_lat_lon_alt(origin, y, x, -z)
    speed = math.hypot(ve, vn)
    heading = round(math.degrees(math.atan2(ve, vn)) * 100.0) % 36000 if speed > 0.0 else 0
    return mav.adsb_vehicle_encode(
        outsider.id,
        round(lat * 1e7),
        round(lon * 1e7),
        mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC,
        round(alt * 1000.0),
        heading,
        min(round(speed * 100.0), 0xFFFF),
        max(-0x8000, min(0x7FFF, round(vu * 100.0))),
        f"OUT{outsider.id}"[:8].encode("ascii"),
        EMITTER_TYPE,
        0,
        ADSB_FLAGS,
        0,
    )


__all__ = [
    "ADSB_RATE_HZ",
    "ADSB_VEHICLE",
    "MAX_ICAO",
    "TrafficClock",
    "TrafficScript",
    "adsb_report",
    "parse_traffic",
    "script_of",
    "velocity_at",
]
