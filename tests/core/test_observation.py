"""Observation (docs/model.md, section 2): pixel/angle mapping, the sphere rule, the filters."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from visswarm_fly.core import render_observation
from visswarm_fly.core.kernels import pixel_tables
from visswarm_fly.core.observation import (
    add_position_noise,
    neighbours_in_view,
    visible_mask,
)
from visswarm_fly.core.params import ObservationConfig
from visswarm_fly.core.reference import pixel_angles, reference_render

H, W = 181, 360


def at(dist: float, theta_deg: float, phi_deg: float) -> list[float]:
    """A point at distance `dist` in direction (θ, φ) of L, degrees."""
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return [dist * np.cos(t) * np.cos(p), dist * np.cos(t) * np.sin(p), dist * np.sin(t)]


def test_row_and_column_angles() -> None:
    theta, phi = pixel_angles((H, W))
    assert theta[0] == pytest.approx(np.pi / 2) and theta[-1] == pytest.approx(-np.pi / 2)
    assert theta[90] == pytest.approx(0.0, abs=1e-15)
    assert np.diff(theta) == pytest.approx(np.full(H - 1, -np.pi / 180))
    assert phi[0] == 0.0 and phi[90] == pytest.approx(np.pi / 2) and phi[-1] < 2 * np.pi
    sin_t, cos_t, cos_p, sin_p = pixel_tables(H, W)
    np.testing.assert_array_equal(np.stack([sin_t, cos_t]), [np.sin(theta), np.cos(theta)])
    np.testing.assert_array_equal(np.stack([cos_p, sin_p]), [np.cos(phi), np.sin(phi)])


@pytest.mark.parametrize(("row", "col"), [(90, 0), (30, 45), (150, 300), (1, 200), (179, 359)])
def test_a_small_far_sphere_lights_its_own_pixel(row: int, col: int) -> None:
    theta, phi = pixel_angles((H, W))
    centre = at(100.0, np.degrees(theta[row]), np.degrees(phi[col]))
    image = render_observation([centre], radius=0.3)
    assert image[row, col]
    lit = np.argwhere(image)
    assert np.all(np.abs(lit[:, 0] - row) <= 1)
    # Centred on that column (near a pole the 0.17° disc spans many columns).
    offset = (lit[:, 1] - col + W // 2) % W - W // 2
    assert abs(offset.mean()) < 0.5 and np.abs(offset).max() <= max(1, 0.2 / np.cos(theta[row]))


def test_a_neighbour_on_plus_x_is_centred_on_column_0_and_wraps_to_the_last_column() -> None:
    image = render_observation([[3.0, 0.0, 0.0]], radius=0.5)
    lit_rows, lit_cols = np.nonzero(image)
    assert image[90, 0] and image[90, 1] and image[90, W - 1]
    assert set(lit_cols) <= set(range(0, 11)) | set(range(W - 10, W))
    # Symmetric about column 0 (φ = 0) across the seam and about the equator row 90.
    np.testing.assert_array_equal(image[:, 1:11], image[:, W - 1 : W - 11 : -1])
    np.testing.assert_array_equal(image[80:91], image[100:89:-1])
    assert lit_rows.min() == 180 - lit_rows.max()


def test_a_neighbour_straight_up_covers_the_top_rows_around_the_pole() -> None:
    image = render_observation([[0.0, 0.0, 3.0]], radius=0.5)
    assert image[:9].all()  # α = asin(0.5/3) = 9.6°: rows 0..9 (θ >= 80.4°) all round
    assert not image[11:].any()
    below = render_observation([[0.0, 0.0, -3.0]], radius=0.5)
    np.testing.assert_array_equal(below, image[::-1])


def test_inside_a_sphere_the_whole_hemisphere_towards_it_is_lit() -> None:
    image = render_observation([[0.1, 0.0, 0.0]], radius=0.5)
    theta, phi = pixel_angles((H, W))
    facing = (np.cos(theta)[:, None] * np.cos(phi)[None, :]) >= 0.0
    np.testing.assert_array_equal(image, facing)
    above = render_observation([[0.0, 0.0, 0.1]], radius=0.5)
    assert above[:91].all() and not above[91:].any()  # the equator row has d·c = 0: lit (>=)
    assert render_observation([[0.0, 0.0, 0.0]]).all()  # at the very centre: everything


def test_overlapping_silhouettes_count_once_and_order_does_not_matter() -> None:
    a, b = [3.0, 0.0, 0.0], [3.0, 0.4, 0.1]
    one = render_observation([a, b])
    np.testing.assert_array_equal(one, render_observation([b, a]))
    np.testing.assert_array_equal(one, render_observation([a]) | render_observation([b]))
    assert one.dtype == np.bool_


def test_no_neighbours_and_non_finite_neighbours_light_nothing() -> None:
    assert not render_observation(np.zeros((0, 3))).any()
    assert not render_observation([[np.nan, 0.0, 1.0], [np.inf, 1.0, 0.0]]).any()


@pytest.mark.parametrize("resolution", [(91, 180), (45, 64), (2, 3), (7, 1)])
def test_any_resolution(resolution: tuple[int, int]) -> None:
    centres = [[2.0, 1.0, 0.5], [0.0, -1.0, -3.0]]
    image = render_observation(centres, 0.5, resolution)
    assert image.shape == resolution
    np.testing.assert_array_equal(image, reference_render(centres, 0.5, resolution))


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="resolution"):
        render_observation([[1.0, 0, 0]], 0.5, (1, 360))
    with pytest.raises(ValueError, match="radius"):
        render_observation([[1.0, 0, 0]], -0.5)
    with pytest.raises(ValueError, match="shape"):
        render_observation([[1.0, 0.0]])


@pytest.mark.parametrize(
    ("theta_deg", "phi_deg"),
    [(0, 0), (0, 137), (30, 10), (-45, 250), (60, 300), (80, 20), (-85, 170), (89, 45)],
)
def test_cos_weighted_area_of_a_sphere_is_its_solid_angle(theta_deg: float, phi_deg: float) -> None:
    d_alpha = 2 * np.pi / W
    theta, _ = pixel_angles((H, W))
    for dist in (2.0, 3.0, 5.0):
        image = render_observation([at(dist, theta_deg, phi_deg)], radius=0.5)
        area = d_alpha**2 * np.sum(image * np.cos(theta)[:, None])
        solid_angle = 2 * np.pi * (1 - np.sqrt(1 - 0.25 / dist**2))
        assert image.sum() > 30
        assert area == pytest.approx(solid_angle, rel=0.05)


# ---------------------------------------------------------------- what the agent can see


def test_range_limit_keeps_centres_within_range_inclusive() -> None:
    offsets = np.array([[3.0, 4.0, 0.0], [6.0, 8.0, 0.0], [0.0, 0.0, 10.0001]])
    config = ObservationConfig(range=10.0)
    np.testing.assert_array_equal(visible_mask(offsets, config), [True, True, False])
    np.testing.assert_array_equal(neighbours_in_view(offsets, config, None), offsets[:2])
    assert visible_mask(offsets, ObservationConfig()).all()


def test_vertical_blind_spot_keeps_elevations_within_45_degrees() -> None:
    config = ObservationConfig(blind_spots="vertical")
    offsets = np.array([at(5, 44.9, 10), at(5, 45.1, 10), at(5, -44.9, 200), at(5, -46, 200),
                        [0.0, 0.0, 2.0], at(5, 0, 90)])
    np.testing.assert_array_equal(
        visible_mask(offsets, config), [True, False, True, False, False, True]
    )


def test_uvdar_blind_spot_also_drops_the_two_side_gaps() -> None:
    config = ObservationConfig(blind_spots="uvdar")
    phis = [0.0, 1.39, 1.41, 1.74, 1.76, 3.14, 4.53, 4.55, 4.88, 4.90, 6.2]
    offsets = np.array([at(5, 10, np.degrees(p)) for p in phis] + [at(5, 50, 0)])
    expected = [True, True, False, False, True, True, True, False, False, True, True, False]
    np.testing.assert_array_equal(visible_mask(offsets, config), expected)
    # φ is measured in [0, 2π): a point at φ = -1.6 rad (= 4.68) is in the second gap.
    assert not visible_mask(np.array([at(5, 0, np.degrees(-1.6))]), config)[0]


def test_noise_comes_from_the_callers_generator_and_only_when_asked() -> None:
    offsets = np.array([[3.0, 0.0, 0.0], [0.0, 4.0, 1.0]])
    config = ObservationConfig(noise_std=0.2)
    seen = neighbours_in_view(offsets, config, np.random.default_rng(7))
    expected = offsets + np.random.default_rng(7).normal(0.0, 0.2, size=(2, 3))
    np.testing.assert_array_equal(seen, expected)
    rng = np.random.default_rng(7)
    state = rng.bit_generator.state
    np.testing.assert_array_equal(neighbours_in_view(offsets, ObservationConfig(), rng), offsets)
    assert rng.bit_generator.state == state  # noise_std = 0 draws nothing
    with pytest.raises(ValueError, match="Generator"):
        add_position_noise(offsets, 0.2, None)


def test_noise_statistics_and_filters_apply_to_the_noisy_position() -> None:
    rng = np.random.default_rng(1)
    offsets = np.tile([[10.0, 0.0, 0.0]], (4000, 1))
    noisy = add_position_noise(offsets, 0.5, rng)
    assert np.std(noisy - offsets, axis=0) == pytest.approx([0.5] * 3, rel=0.05)
    config = dataclasses.replace(ObservationConfig(), noise_std=0.5, range=10.0)
    kept = neighbours_in_view(offsets, config, np.random.default_rng(2))
    assert 0.3 * 4000 < len(kept) < 0.7 * 4000  # about half fall beyond 10 m
    assert np.all(np.linalg.norm(kept, axis=1) <= 10.0)


def test_non_finite_and_empty_inputs() -> None:
    offsets = np.array([[np.nan, 0.0, 0.0], [1.0, 2.0, 0.0], [np.inf, 0.0, 0.0]])
    np.testing.assert_array_equal(
        neighbours_in_view(offsets, ObservationConfig()), [[1.0, 2.0, 0.0]]
    )
    assert neighbours_in_view(np.zeros((0, 3)), ObservationConfig(blind_spots="uvdar")).shape == (
        0,
        3,
    )
