"""Frames of docs/model.md section 1: W/L/S round trips, ENU <-> NED, heading <-> PX4 yaw."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visswarm_fly.core.frames import (
    cartesian_to_spherical,
    enu_to_ned,
    heading_to_yaw,
    local_to_world_vector,
    ned_to_enu,
    rz,
    spherical_to_cartesian,
    world_to_local,
    wrap_angle,
    yaw_to_heading,
)

coordinate = st.floats(-100, 100)
points = st.lists(coordinate, min_size=3, max_size=3).map(np.array)
angles = st.floats(-10, 10)


def test_rz_matches_the_spec_matrix_and_stacks() -> None:
    np.testing.assert_allclose(rz(math.pi / 2), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    stack = rz(np.array([0.0, math.pi]))
    assert stack.shape == (2, 3, 3)
    np.testing.assert_allclose(stack[1], np.diag([-1.0, -1.0, 1.0]), atol=1e-15)


def test_world_to_local_known_values() -> None:
    # An agent at (1, 1, 0) heading north (ψ = π/2): a point north of it is ahead (+x of L).
    np.testing.assert_allclose(
        world_to_local([1.0, 3.0, 5.0], [1.0, 1.0, 0.0], math.pi / 2), [2.0, 0.0, 5.0], atol=1e-12
    )
    # ... and a point east of it is on its right (-y of L).
    np.testing.assert_allclose(
        world_to_local([4.0, 1.0, 0.0], [1.0, 1.0, 0.0], math.pi / 2), [0.0, -3.0, 0.0], atol=1e-12
    )


@given(points, points, angles)
def test_world_local_round_trip(x: np.ndarray, p: np.ndarray, heading: float) -> None:
    local = world_to_local(x, p, heading)
    np.testing.assert_allclose(local_to_world_vector(local, heading) + p, x, atol=1e-9)
    assert np.linalg.norm(local) == pytest.approx(np.linalg.norm(x - p), abs=1e-9)


def test_per_point_headings_equal_one_call_per_agent() -> None:
    rng = np.random.default_rng(0)
    x, p, psi = rng.normal(size=(5, 3)), rng.normal(size=(5, 3)), rng.uniform(-3, 3, 5)
    batched = world_to_local(x, p, psi)
    rotated = local_to_world_vector(x, psi)
    for i in range(5):
        np.testing.assert_allclose(batched[i], world_to_local(x[i], p[i], psi[i]), atol=1e-14)
        np.testing.assert_allclose(rotated[i], rz(psi[i]) @ x[i], atol=1e-14)


def test_spherical_known_values() -> None:
    np.testing.assert_allclose(cartesian_to_spherical([0.0, 2.0, 0.0]), [2.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(cartesian_to_spherical([0.0, 0.0, -3.0]), [3.0, -math.pi / 2, 0.0])
    np.testing.assert_allclose(cartesian_to_spherical([1.0, -1.0, 0.0])[2], 7 * math.pi / 4)
    np.testing.assert_allclose(
        spherical_to_cartesian([2.0, math.pi / 6, math.pi]), [-math.sqrt(3), 0.0, 1.0], atol=1e-12
    )


@given(points)
def test_spherical_round_trip(x: np.ndarray) -> None:
    s = cartesian_to_spherical(x)
    assert -math.pi / 2 <= s[1] <= math.pi / 2
    assert 0.0 <= s[2] < 2 * math.pi
    np.testing.assert_allclose(spherical_to_cartesian(s), x, atol=1e-9)


def test_enu_ned_known_values_and_round_trip() -> None:
    np.testing.assert_array_equal(enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0])
    stack = np.arange(12.0).reshape(4, 3)
    np.testing.assert_array_equal(ned_to_enu(enu_to_ned(stack)), stack)


@pytest.mark.parametrize(
    ("heading", "yaw"),
    [
        (0.0, math.pi / 2),  # east
        (math.pi / 2, 0.0),  # north
        (math.pi, -math.pi / 2),  # west
        (-math.pi / 2, math.pi),  # south
    ],
)
def test_heading_to_px4_yaw_known_values(heading: float, yaw: float) -> None:
    assert heading_to_yaw(heading) == pytest.approx(yaw)
    assert yaw_to_heading(yaw) == pytest.approx(wrap_angle(heading))


@given(angles)
def test_heading_yaw_round_trip_and_range(heading: float) -> None:
    yaw = heading_to_yaw(heading)
    assert -math.pi < yaw <= math.pi
    back = yaw_to_heading(yaw)
    assert math.cos(back - heading) == pytest.approx(1.0)


def test_wrap_angle() -> None:
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)


def test_wrap_angle_is_numpy_s_remainder_to_the_bit() -> None:
    rng = np.random.default_rng(8)
    angles = [*rng.uniform(-20.0, 20.0, 20000).tolist(), 0.0, -0.0, math.pi, -math.pi, 1e-300]
    for angle in angles:
        wrapped = float(np.mod(angle + np.pi, 2 * np.pi) - np.pi)
        expected = np.pi if wrapped == -np.pi else wrapped
        assert wrap_angle(angle).hex() == expected.hex()
    assert math.isnan(wrap_angle(math.nan))
