"""The scalar fast path of `geodetic_to_enu` (one fix or one neighbour pose) against the
array path it shortcuts: same formulas, so equal to well under a micrometre."""

from __future__ import annotations

import numpy as np

from visswarm_fly.fadar.geodesy import ecef_to_enu, geodetic_to_ecef, geodetic_to_enu, point_to_enu
from visswarm_fly.mission.schema import Origin


def _array_path(lat: float, lon: float, alt: float, origin: Origin) -> np.ndarray:
    return ecef_to_enu(geodetic_to_ecef(np.array(lat), np.array(lon), np.array(alt)), origin)


def test_scalar_path_equals_the_array_path() -> None:
    rng = np.random.default_rng(14)
    origins = [
        Origin(),
        Origin(-33.9, 151.2, 40.0),
        Origin(0.0, 0.0, 0.0),
        Origin(78.2, -15.6, 5.0),
    ]
    worst = 0.0
    for origin in origins:
        for _ in range(500):
            # A flying field (within ~5 km, -50..500 m) and, rarely, far away.
            spread = 0.05 if rng.random() < 0.9 else 20.0
            lat = float(np.clip(origin.lat + rng.uniform(-spread, spread), -89.9, 89.9))
            lon = float(origin.lon + rng.uniform(-spread, spread))
            alt = float(origin.alt + rng.uniform(-50.0, 500.0))
            fast = geodetic_to_enu(lat, lon, alt, origin)
            assert fast.shape == (3,) and fast.dtype == np.float64
            assert np.array_equal(fast, np.array(point_to_enu(lat, lon, alt, origin)))
            reference = _array_path(lat, lon, alt, origin)
            scale = max(1.0, float(np.abs(reference).max()))
            worst = max(worst, float(np.abs(fast - reference).max()) / scale)
    assert worst < 1e-12, worst  # relative: ~1e-9 m at a few km


def test_non_float_inputs_take_the_array_path() -> None:
    origin = Origin()
    ints = geodetic_to_enu(50, 14, 300, origin)  # JSON may give integers
    assert np.allclose(ints, geodetic_to_enu(50.0, 14.0, 300.0, origin), atol=1e-9)
    many = geodetic_to_enu(np.array([50.0, 50.001]), np.array([14.0, 14.001]), 300.0, origin)
    assert many.shape == (2, 3)
    assert np.allclose(many[1], geodetic_to_enu(50.001, 14.001, 300.0, origin), atol=1e-9)
