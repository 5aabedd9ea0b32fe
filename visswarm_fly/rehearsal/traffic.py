"""The mission's outsiders in a rehearsal: `world.traffic` as the SITL stub reports it.

`visswarm-fly sitl --mission M` makes every vehicle report each outsider of M's
`world.traffic` present as MAVLink ADSB_VEHICLE (`sitl.traffic`: the report built by
`adsb_report` through the stub's geodesy about the mission's origin, `ADSB_RATE_HZ` per
outsider); MAVSDK's Transponder plugin hands each to the agent's vehicle as an
`AdsbVehicle`, which its `OutsiderTable` takes. A rehearsed vehicle hears them the same way:
`RehearsalTraffic.reports(now)` gives the stub's ADSB_VEHICLE messages at `now` (packed and
parsed as on the wire), each converted field by field as MAVSDK converts it
(`adsb_vehicle_of`), for the vehicle to offer to its table (`model_vehicle.ModelVehicle`).

Time: traffic time (a path's t) is mission time, 0 at swarm on (the ground station's
`t0`, monotonic s on the rehearsal's virtual clock); before it no outsider is reported.
Every vehicle's stream is due at `boot + stream_phase(sysid) + k / rate_hz` (the stub's
schedule: its streams staggered by system id from the fleet's start). Pure but for the
MAVLink encoder; times in s.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.agent.outsiders import AdsbReport
from visswarm_fly.mission.schema import Mission
from visswarm_fly.sitl.geodesy import GeoPoint
from visswarm_fly.sitl.traffic import TrafficClock, script_of

STUB_SYSID = 1  # the encoder's system id (a report's source is not looked at)


def stream_phase(sysid: int) -> float:
    """The stub's stagger of vehicle `sysid`'s streams after its boot (s): as
    `sitl.vehicle.Vehicle` staggers them, so the vehicles' packets do not all leave at once."""
    return (sysid * 0.0037) % 0.02


def _f32(x: float) -> float:
    return float(np.float32(x))


def adsb_vehicle_of(msg: mavlink.MAVLink_adsb_vehicle_message) -> AdsbReport:
    """ADSB_VEHICLE as MAVSDK's Transponder plugin converts it (`AdsbVehicle`: lat/lon degE7
    -> deg as doubles; altitude mm -> m, heading cdeg -> deg, velocities cm/s -> m/s as
    floats of 32 bits; tslc s; the callsign up to its first NUL)."""
    callsign = msg.callsign
    if isinstance(callsign, bytes | bytearray):
        callsign = callsign.decode("ascii", errors="replace")
    return AdsbReport(
        icao_address=int(msg.ICAO_address),
        latitude_deg=msg.lat * 1e-7,
        longitude_deg=msg.lon * 1e-7,
        absolute_altitude_m=_f32(msg.altitude * 1e-3),
        heading_deg=_f32(msg.heading * 1e-2),
        horizontal_velocity_m_s=_f32(msg.hor_velocity * 1e-2),
        vertical_velocity_m_s=_f32(msg.ver_velocity * 1e-2),
        tslc_s=int(msg.tslc),
        emitter_type=int(msg.emitter_type),
        callsign=str(callsign).split("\x00", 1)[0],
    )


class RehearsalTraffic:
    """The mission's `world.traffic` as ADSB_VEHICLE reports, on the rehearsal's clock.

    `boot`: monotonic s of the fleet's start (the streams' schedule); `mission_start`:
    returns the mission's time 0 (monotonic s) once the swarm is on, None before."""

    def __init__(self, mission: Mission, boot: float, source: str = "mission") -> None:
        traffic = mission.world.traffic if mission.world is not None else ()
        o = mission.origin
        origin = GeoPoint(o.lat, o.lon, o.alt)
        self.script = script_of(traffic, source, origin)  # InputError: an id above 24 bits
        self.clock = TrafficClock(self.script, origin, epoch=math.inf)
        self.boot = boot
        self.period = 1.0 / self.script.rate_hz
        self.mission_start: Callable[[], float | None] = lambda: None
        self.reports_sent = 0
        self._mav = mavlink.MAVLink(None, srcSystem=STUB_SYSID, srcComponent=1)
        self._parser = mavlink.MAVLink(None, srcSystem=STUB_SYSID, srcComponent=1)

    @classmethod
    def of(cls, mission: Mission, boot: float) -> RehearsalTraffic | None:
        """The mission's traffic, None when it has no outsider."""
        if mission.world is None or not mission.world.traffic:
            return None
        return cls(mission, boot)

    def next_due(self, sysid: int, now: float) -> float:
        """The first instant after `now` (monotonic s) at which vehicle `sysid` reports."""
        start = self.boot + stream_phase(sysid)
        k = math.floor((now - start) / self.period) + 1 if now >= start else 0
        due = start + k * self.period
        return due if due > now else due + self.period

    def reports(self, now: float) -> list[AdsbReport]:
        """What MAVSDK hands over for the stub's ADSB_VEHICLE messages at `now` (monotonic
        s): one per outsider present at mission time `now - t0`, in the script's order;
        none before the swarm is on."""
        t0 = self.mission_start()
        if t0 is None:
            return []
        self.clock.epoch = t0
        out = []
        for msg in self.clock.reports(self._mav, now):
            wire = self._parser.decode(bytearray(msg.pack(self._mav)))  # as MAVSDK reads it
            out.append(adsb_vehicle_of(wire))
        self.reports_sent += len(out)
        return out


__all__ = ["RehearsalTraffic", "adsb_vehicle_of", "stream_phase"]
