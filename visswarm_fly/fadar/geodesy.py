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
    return ecef_to_enu(geodetic_to_ecef(lat, lon, alt), origin)


def enu_to_geodetic(enu: ArrayLike, origin: Origin) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Local ENU (..., 3) about `origin` -> (lat deg, lon deg, alt m)."""
    return ecef_to_geodetic(enu_to_ecef(enu, origin))
