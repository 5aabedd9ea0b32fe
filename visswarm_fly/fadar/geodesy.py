"""WGS-84 geodetic (lat, lon, alt) <-> ECEF <-> local ENU about the mission `Origin`.

Degrees for lat/lon, metres for everything else. `alt` is taken as height above the
WGS-84 ellipsoid; the mission origin's `alt` is given in the same datum as the vehicles'
altitudes (both AMSL in practice), so the geoid offset, nearly constant over a flying
field, cancels. All functions are vectorised: scalars or arrays of any matching shape.
Velocities need no conversion here: NED and ENU differ by a swap
(`visswarm_fly.core.frames.ned_to_enu`) and the local frame's curvature over a field of
a few km is negligible.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.mission.schema import Origin

FloatArray = NDArray[np.float64]

WGS84_A = 6378137.0  # semi-major axis, m
WGS84_F = 1.0 / 298.257223563  # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared
WGS84_B = WGS84_A * (1.0 - WGS84_F)  # semi-minor axis, m
_EP2 = (WGS84_A**2 - WGS84_B**2) / WGS84_B**2  # second eccentricity squared


def geodetic_to_ecef(lat: ArrayLike, lon: ArrayLike, alt: ArrayLike) -> FloatArray:
    """(lat, lon deg, alt m) -> ECEF (..., 3), m."""
    phi = np.radians(np.asarray(lat, dtype=float))
    lam = np.radians(np.asarray(lon, dtype=float))
    h = np.asarray(alt, dtype=float)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(phi) ** 2)
    x = (n + h) * np.cos(phi) * np.cos(lam)
    y = (n + h) * np.cos(phi) * np.sin(lam)
    z = (n * (1.0 - WGS84_E2) + h) * np.sin(phi)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(ecef: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ECEF (..., 3) m -> (lat deg, lon deg, alt m); Bowring's method, ~0.1 mm near the surface."""
    e = np.asarray(ecef, dtype=float)
    x, y, z = e[..., 0], e[..., 1], e[..., 2]
    p = np.hypot(x, y)
    theta = np.arctan2(z * WGS84_A, p * WGS84_B)
    phi = np.arctan2(
        z + _EP2 * WGS84_B * np.sin(theta) ** 3, p - WGS84_E2 * WGS84_A * np.cos(theta) ** 3
    )
    # One Newton-like refinement makes it exact to well under a millimetre at flying heights.
    for _ in range(2):
        n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(phi) ** 2)
        h = p / np.cos(phi) - n
        phi = np.arctan2(z, p * (1.0 - WGS84_E2 * n / (n + h)))
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(phi) ** 2)
    h = p / np.cos(phi) - n
    return np.degrees(phi), np.degrees(np.arctan2(y, x)), h


def _enu_rotation(origin: Origin) -> FloatArray:
    """Rows: the east, north and up unit vectors of the origin, in ECEF."""
    phi, lam = np.radians(origin.lat), np.radians(origin.lon)
    sp, cp, sl, cl = np.sin(phi), np.cos(phi), np.sin(lam), np.cos(lam)
    return np.array([[-sl, cl, 0.0], [-sp * cl, -sp * sl, cp], [cp * cl, cp * sl, sp]])


def ecef_to_enu(ecef: ArrayLike, origin: Origin) -> FloatArray:
    """ECEF (..., 3) -> local ENU (..., 3) about `origin`, m."""
    o = geodetic_to_ecef(origin.lat, origin.lon, origin.alt)
    return (np.asarray(ecef, dtype=float) - o) @ _enu_rotation(origin).T


def enu_to_ecef(enu: ArrayLike, origin: Origin) -> FloatArray:
    """Local ENU (..., 3) about `origin` -> ECEF (..., 3), m."""
    o = geodetic_to_ecef(origin.lat, origin.lon, origin.alt)
    return np.asarray(enu, dtype=float) @ _enu_rotation(origin) + o


def geodetic_to_enu(lat: ArrayLike, lon: ArrayLike, alt: ArrayLike, origin: Origin) -> FloatArray:
    """(lat, lon deg, alt m) -> local ENU (..., 3) about `origin`, m."""
    if type(lat) is float and type(lon) is float and type(alt) is float:
        return np.array(point_to_enu(lat, lon, alt, origin))
    return ecef_to_enu(geodetic_to_ecef(lat, lon, alt), origin)


@functools.lru_cache(maxsize=8)
def _origin_frame(origin: Origin) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    """The origin's ECEF point and its ENU rotation (row-major), as plain floats."""
    o = geodetic_to_ecef(origin.lat, origin.lon, origin.alt)
    rotation = _enu_rotation(origin)
    return (float(o[0]), float(o[1]), float(o[2])), tuple(float(v) for v in rotation.flat)


@functools.lru_cache(maxsize=1024)
def point_to_enu(lat: float, lon: float, alt: float, origin: Origin) -> tuple[float, float, float]:
    """One point's `geodetic_to_enu` in scalar arithmetic (the agent converts every fix and
    every neighbour pose: numpy's per-call cost was most of that); the same formulas, equal
    to the array path within 1e-9 m near the origin (tests/fadar/test_geodesy_scalar.py).
    Pure, so a point converted once is not converted again (every receiver of one pose in
    one process: the ground station's link and table, a rehearsal's nodes)."""
    phi, lam = math.radians(lat), math.radians(lon)
    sp, cp = math.sin(phi), math.cos(phi)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sp**2)
    dx = (n + alt) * cp * math.cos(lam)
    dy = (n + alt) * cp * math.sin(lam)
    dz = (n * (1.0 - WGS84_E2) + alt) * sp
    (ox, oy, oz), r = _origin_frame(origin)
    dx, dy, dz = dx - ox, dy - oy, dz - oz
    return (
        dx * r[0] + dy * r[1] + dz * r[2],
        dx * r[3] + dy * r[4] + dz * r[5],
        dx * r[6] + dy * r[7] + dz * r[8],
    )


def enu_to_geodetic(enu: ArrayLike, origin: Origin) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Local ENU (..., 3) about `origin` -> (lat deg, lon deg, alt m)."""
    return ecef_to_geodetic(enu_to_ecef(enu, origin))
