"""WGS-84 geodesy against known values and round trips."""

from __future__ import annotations

import numpy as np
import pytest

from visswarm_fly.fadar.geodesy import (
    ecef_to_geodetic,
    enu_to_geodetic,
    geodetic_to_ecef,
    geodetic_to_enu,
)
from visswarm_fly.mission.schema import Origin

ORIGIN = Origin(lat=50.0764, lon=14.4180, alt=300.0)


def test_ecef_known_values() -> None:
    # On the equator at the prime meridian the ECEF x is the semi-major axis.
    assert np.allclose(geodetic_to_ecef(0.0, 0.0, 0.0), [6378137.0, 0.0, 0.0])
    # At the north pole z is the semi-minor axis.
    assert np.allclose(geodetic_to_ecef(90.0, 0.0, 0.0), [0.0, 0.0, 6356752.314245], atol=1e-6)
    # Equator, 90 deg east, 100 m up.
    assert np.allclose(geodetic_to_ecef(0.0, 90.0, 100.0), [0.0, 6378237.0, 0.0], atol=1e-6)


def test_origin_is_zero_and_up_is_up() -> None:
    assert np.allclose(geodetic_to_enu(ORIGIN.lat, ORIGIN.lon, ORIGIN.alt, ORIGIN), 0.0, atol=1e-6)
    up = geodetic_to_enu(ORIGIN.lat, ORIGIN.lon, ORIGIN.alt + 10.0, ORIGIN)
    assert np.allclose(up, [0.0, 0.0, 10.0], atol=1e-6)


def test_a_point_100m_north_and_east() -> None:
    # Radii of curvature at the origin latitude (textbook formulas): meridian M, prime vertical N.
    a, e2 = 6378137.0, 0.00669437999014
    s2 = np.sin(np.radians(ORIGIN.lat)) ** 2
    m = a * (1 - e2) / (1 - e2 * s2) ** 1.5
    n = a / np.sqrt(1 - e2 * s2)
    north = geodetic_to_enu(ORIGIN.lat + np.degrees(100.0 / m), ORIGIN.lon, ORIGIN.alt, ORIGIN)
    assert north[0] == pytest.approx(0.0, abs=1e-6)
    assert north[1] == pytest.approx(100.0, abs=0.01)
    assert north[2] == pytest.approx(-(100.0**2) / (2 * m), abs=1e-3)  # the earth curves away
    dlon = np.degrees(100.0 / (n * np.cos(np.radians(ORIGIN.lat))))
    east = geodetic_to_enu(ORIGIN.lat, ORIGIN.lon + dlon, ORIGIN.alt, ORIGIN)
    assert east[0] == pytest.approx(100.0, abs=0.01)
    assert abs(east[1]) < 0.01


def test_round_trips_below_a_millimetre_over_a_kilometre() -> None:
    rng = np.random.default_rng(1)
    enu = rng.uniform(-1000.0, 1000.0, size=(200, 3))
    enu[:, 2] = rng.uniform(-50.0, 200.0, size=200)
    lat, lon, alt = enu_to_geodetic(enu, ORIGIN)
    back = geodetic_to_enu(lat, lon, alt, ORIGIN)
    assert np.max(np.abs(back - enu)) < 1e-3
    assert lat.shape == (200,)
    ecef = geodetic_to_ecef(lat, lon, alt)
    lat2, _lon2, alt2 = ecef_to_geodetic(ecef)
    assert np.max(np.abs(lat2 - lat)) < 1e-9
    assert np.max(np.abs(alt2 - alt)) < 1e-3


def test_far_away_origin() -> None:
    south = Origin(lat=-33.9, lon=151.2, alt=20.0)
    enu = np.array([[250.0, -400.0, 30.0]])
    lat, lon, alt = enu_to_geodetic(enu, south)
    assert lat[0] < south.lat and lon[0] > south.lon
    assert np.allclose(geodetic_to_enu(lat, lon, alt, south), enu, atol=1e-3)
