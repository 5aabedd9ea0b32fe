"""Local NED metres <-> WGS84 latitude/longitude, the way PX4 does it.

PX4 (lib/geo MapProjection) uses an azimuthal equidistant projection on a sphere of
radius 6 371 000 m about a reference point (the EKF origin = home). The stub uses the
same, so GLOBAL_POSITION_INT and LOCAL_POSITION_NED agree as they do on PX4. Over the
few hundred metres of a swarm flight it matches any other sane flat-earth conversion
to well under a millimetre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True)
class GeoPoint:
    """A geodetic position: latitude and longitude in degrees (WGS84), altitude AMSL in m."""

    lat: float
    lon: float
    alt: float


def ned_to_geodetic(origin: GeoPoint, north: float, east: float, down: float) -> GeoPoint:
    """The geodetic position of a point `north, east, down` metres from `origin`."""
    return GeoPoint(*ned_to_lat_lon_alt(origin, north, east, down))


def ned_to_lat_lon_alt(
    origin: GeoPoint, north: float, east: float, down: float
) -> tuple[float, float, float]:
    """`ned_to_geodetic` as (lat, lon in degrees, alt in m AMSL): a telemetry's, 30 a second."""
    lat0 = math.radians(origin.lat)
    lon0 = math.radians(origin.lon)
    x_rad = north / EARTH_RADIUS_M
    y_rad = east / EARTH_RADIUS_M
    c = math.hypot(x_rad, y_rad)
    if c > 0.0:
        sin_c, cos_c = math.sin(c), math.cos(c)
        lat = math.asin(cos_c * math.sin(lat0) + x_rad * sin_c * math.cos(lat0) / c)
        lon = lon0 + math.atan2(
            y_rad * sin_c, c * math.cos(lat0) * cos_c - x_rad * math.sin(lat0) * sin_c
        )
    else:
        lat, lon = lat0, lon0
    return math.degrees(lat), math.degrees(lon), origin.alt - down


def geodetic_to_ned(origin: GeoPoint, point: GeoPoint) -> tuple[float, float, float]:
    """(north, east, down) in metres of `point` relative to `origin`."""
    lat0 = math.radians(origin.lat)
    lat = math.radians(point.lat)
    d_lon = math.radians(point.lon - origin.lon)
    cos_d_lon = math.cos(d_lon)
    arg = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_d_lon
    c = math.acos(max(-1.0, min(1.0, arg)))
    k = c / math.sin(c) if abs(c) > 0.0 else 1.0
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_d_lon)
    east = k * math.cos(lat) * math.sin(d_lon)
    return north * EARTH_RADIUS_M, east * EARTH_RADIUS_M, origin.alt - point.alt
