"""The world's geometry: kernel layout, signed surface distances, outsiders' paths, contacts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visswarm_fly.core.obstacles import (
    Box,
    Cylinder,
    Sphere,
    Traffic,
    contact_onsets,
    empty_obstacles,
    obstacle_arrays,
    outsider_distances,
    surface_distances,
    traffic_at,
)

POLE = Cylinder(center=(2.0, 1.0), radius=0.5, bottom=0.0, top=10.0)
HOUSE = Box(min=(10.0, -2.0, 0.0), max=(14.0, 2.0, 6.0))
BALL = Sphere(center=(0.0, 20.0, 5.0), radius=2.0)


def test_arrays_have_the_kernel_layout_in_the_order_given() -> None:
    arrays = obstacle_arrays((HOUSE, POLE, BALL, Cylinder((5.0, 5.0), 1.0, -1.0, 3.0)))
    np.testing.assert_array_equal(arrays.cylinders, [[2, 1, 0.5, 0, 10], [5, 5, 1, -1, 3]])
    np.testing.assert_array_equal(arrays.boxes, [[10, -2, 0, 14, 2, 6]])
    np.testing.assert_array_equal(arrays.spheres, [[0, 20, 5, 2]])
    for a in arrays:
        assert a.dtype == np.float64 and a.flags.c_contiguous
    assert arrays.total == 4
    empty = empty_obstacles()
    assert [a.shape for a in empty] == [(0, 5), (0, 6), (0, 4)] and empty.total == 0


@pytest.mark.parametrize(
    ("point", "expected"),
    [
        ((5.0, 1.0, 5.0), 2.5),  # beside the side
        ((2.0, 1.0, 12.0), 2.0),  # above the top cap, on the axis
        ((2.0, 1.0, -3.0), 3.0),  # below the bottom
        ((5.5, 1.0, 14.0), 5.0),  # off the rim: 3 out, 4 up
        ((2.2, 1.0, 5.0), -0.3),  # inside, nearest the side
        ((2.0, 1.0, 9.9), -0.1),  # inside, nearest the top
    ],
)
def test_cylinder_distances(point: tuple[float, float, float], expected: float) -> None:
    assert surface_distances([point], obstacle_arrays([POLE]))[0, 0] == pytest.approx(expected)


@pytest.mark.parametrize(
    ("point", "expected"),
    [
        ((8.0, 0.0, 3.0), 2.0),  # a face
        ((12.0, 0.0, 9.0), 3.0),  # above the roof
        ((17.0, 6.0, 3.0), 5.0),  # an edge: 3 out in x, 4 in y
        ((17.0, 6.0, 18.0), 13.0),  # a corner: (3, 4, 12)
        ((12.0, 0.0, 3.0), -2.0),  # the centre: 2 m from the x and y faces, 3 from z
        ((13.5, 0.0, 3.0), -0.5),
    ],
)
def test_box_distances(point: tuple[float, float, float], expected: float) -> None:
    assert surface_distances([point], obstacle_arrays([HOUSE]))[0, 0] == pytest.approx(expected)


def test_sphere_distances_and_the_column_order() -> None:
    world = obstacle_arrays((BALL, HOUSE, POLE))  # columns: cylinders, boxes, spheres
    d = surface_distances([(0.0, 20.0, 10.0), (0.0, 20.0, 5.5)], world)
    assert d.shape == (2, 3)
    assert d[0, 2] == pytest.approx(3.0) and d[1, 2] == pytest.approx(-1.5)
    assert d[0, 0] == pytest.approx(math.hypot(2.0, 19.0) - 0.5)
    assert surface_distances(np.zeros((0, 3)), world).shape == (0, 3)


def test_distances_agree_with_sampled_surfaces() -> None:
    # The least distance to many points on each surface bounds the exact one from above
    # and comes within the sampling's spacing of it, for points outside.
    rng = np.random.default_rng(5)
    points = rng.uniform(-20.0, 30.0, size=(40, 3))
    world = obstacle_arrays((POLE, HOUSE, BALL))
    exact = surface_distances(points, world)
    u, v = np.meshgrid(np.linspace(0, 1, 200), np.linspace(0, 1, 200))
    phi = 2 * np.pi * u.ravel()
    side = np.stack([2 + 0.5 * np.cos(phi), 1 + 0.5 * np.sin(phi), 10 * v.ravel()], axis=1)
    cap_r = 0.5 * v.ravel()
    caps = [np.stack([2 + cap_r * np.cos(phi), 1 + cap_r * np.sin(phi), np.full_like(phi, z)], 1)
            for z in (0.0, 10.0)]
    pole_surface = np.concatenate([side, *caps])
    outside = exact[:, 0] > 0
    sampled = np.linalg.norm(points[:, None] - pole_surface[None], axis=2).min(axis=1)
    assert np.all(sampled[outside] >= exact[outside, 0] - 1e-9)
    assert np.all(sampled[outside] - exact[outside, 0] < 0.05)


def test_outsider_distances() -> None:
    d = outsider_distances([(0.0, 0.0, 0.0), (3.0, 4.0, 0.0)], [(0.0, 0.0, 10.0)], [1.0])
    np.testing.assert_allclose(d, [[9.0], [math.hypot(5.0, 10.0) - 1.0]])
    assert outsider_distances([(0.0, 0.0, 0.0)], np.zeros((0, 3)), np.zeros(0)).shape == (1, 0)


def test_traffic_moves_linearly_and_is_there_only_along_its_path() -> None:
    plane = Traffic(id=101, radius=1.0, path=((10.0, 0.0, 0.0, 5.0), (20.0, 10.0, -20.0, 15.0),
                                              (30.0, 10.0, -20.0, 15.0)))
    assert plane.position(9.99) is None
    assert plane.position(10.0) == (0.0, 0.0, 5.0)
    assert plane.position(15.0) == pytest.approx((5.0, -10.0, 10.0))
    assert plane.position(25.0) == pytest.approx((10.0, -20.0, 15.0))
    assert plane.position(30.0) == pytest.approx((10.0, -20.0, 15.0))
    assert plane.position(30.01) is None
    still = Traffic(id=102, radius=2.0, path=((5.0, 1.0, 2.0, 3.0),))
    assert still.position(4.0) is None
    assert still.position(5.0) == still.position(1e6) == (1.0, 2.0, 3.0)
    now = traffic_at((plane, still), 12.0)
    np.testing.assert_array_equal(now.places, [0, 1])
    np.testing.assert_array_equal(now.ids, [101, 102])
    np.testing.assert_allclose(now.centres, [(2.0, -4.0, 7.0), (1.0, 2.0, 3.0)])
    np.testing.assert_array_equal(now.radii, [1.0, 2.0])
    later = traffic_at((plane, still), 40.0)
    np.testing.assert_array_equal(later.places, [1])
    assert later.centres.shape == (1, 3)
    nobody = traffic_at((plane,), 0.0)
    assert nobody.centres.shape == (0, 3) and nobody.radii.shape == (0,)


def test_contact_onsets_count_only_new_touches() -> None:
    before = np.array([[True, False], [False, False]])
    now = np.array([[True, True], [True, False]])
    assert contact_onsets(now, before) == 2
    assert contact_onsets(now, now) == 0
    assert contact_onsets(before, now) == 0
