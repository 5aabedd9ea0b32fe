"""The row-interval drawing (visswarm_fly/core/kernels_render.py) on its own hard cases.

The kernel takes each row's lit pixels as one azimuth interval from a formula and checks
the two ends with the exact rule; when the check fails (a rim through a pixel centre), the
formula says "empty" or "whole row", or a row is nearly flat in d·c (pole rows, a neighbour
straight above), it falls back to the exact rule alone. Every case must give the
reference's image pixel for pixel.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from visswarm_fly.core import render_observation, visual_acceleration
from visswarm_fly.core.kernels_render import _atan2
from visswarm_fly.core.reference import pixel_directions, reference_render
from visswarm_fly.core.visual import visual_accelerations_batch

RESOLUTIONS = [(181, 360), (91, 180), (20, 33), (7, 3), (5, 2), (3, 1)]


def unit(theta: float, phi: float) -> np.ndarray:
    return np.array([np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), np.sin(theta)])


def assert_same_image(centres: np.ndarray, radius: float, resolution: tuple[int, int]) -> None:
    image = render_observation(centres, radius, resolution)
    expected = reference_render(centres, radius, resolution)
    mismatch = np.argwhere(image != expected)
    assert mismatch.size == 0, f"pixels differ at {mismatch[:5].tolist()}"


@settings(max_examples=60)
@given(
    st.sampled_from(RESOLUTIONS),
    st.floats(-np.pi / 2, np.pi / 2),
    st.floats(0.0, 2 * np.pi),
    st.floats(1.2, 30.0),
    st.data(),
)
def test_a_rim_through_a_pixel_centre(
    resolution: tuple[int, int], theta: float, phi: float, dist: float, data: st.DataObject
) -> None:
    """R chosen so that one pixel's direction lies exactly on the silhouette's rim."""
    h, w = resolution
    r = data.draw(st.integers(0, h - 1))
    c = data.draw(st.integers(0, w - 1))
    centre = dist * unit(theta, phi)
    d = pixel_directions(resolution)[r, c]
    cos_angle = float(np.clip(d @ centre / dist, -1.0, 1.0))
    if cos_angle <= 0.0:
        return  # behind the observer: no rim there
    radius = dist * np.sqrt(1.0 - cos_angle**2)
    assert_same_image(centre[None, :], radius, resolution)


@settings(max_examples=60)
@given(
    st.sampled_from(RESOLUTIONS),
    st.sampled_from([1.0, -1.0]),
    st.floats(1e-9, 1e-3),
    st.floats(0.0, 2 * np.pi),
    st.floats(0.0, 3.0),
)
def test_straight_above_or_below_and_inside(
    resolution: tuple[int, int], sign: float, tilt: float, phi: float, dist: float
) -> None:
    """Centres within a hair of the vertical (ρ/|c| on both sides of the flat-row guard),
    from inside the sphere to far outside; caps over a pole cover whole rows."""
    centre = dist * unit(sign * (np.pi / 2 - tilt), phi)
    for radius in (0.5, 1.0):
        assert_same_image(centre[None, :], radius, resolution)


@settings(max_examples=60)
@given(
    st.sampled_from(RESOLUTIONS),
    st.lists(
        st.tuples(st.floats(-np.pi / 2, np.pi / 2), st.floats(-0.3, 0.3), st.floats(0.0, 1.5)),
        min_size=1,
        max_size=5,
    ),
    st.sampled_from(["spherical", "planar"]),
)
@example((181, 360), [(1.0, 0.0, 1.0), (0.0, 0.0, 0.0)], "spherical")  # z cancels to ~1e-12
def test_seam_inside_and_overlapping_caps(
    resolution: tuple[int, int], picks: list[tuple[float, float, float]], response: str
) -> None:
    """Caps on the seam (φc near 0, intervals wrapping), from inside the sphere (dist < R: a
    hemisphere, rows full or partial) to just outside (caps wider than a half turn in a
    row), overlapping each other; the fused acceleration is the image's."""
    radius = 0.5
    centres = np.array([radius * (0.2 + 2.0 * s) * unit(t, p) for t, p, s in picks])
    assert_same_image(centres, radius, resolution)
    image = render_observation(centres, radius, resolution)
    starts = np.array([0, len(centres)], dtype=np.int64)
    fused = visual_accelerations_batch(centres, starts, radius, resolution, 80.0, 2.7, response)
    expected = visual_acceleration(image, 80.0, 2.7, response)
    # atol relative to the result's size: a component that cancels to ~0 carries the
    # rounding of the others (seen: 1.2e-12 against 3e-14 next to 251, a flake at 1e-12)
    scale = 1.0 + float(np.abs(expected).sum())
    np.testing.assert_allclose(fused[0], expected, rtol=1e-9, atol=1e-13 * scale)


@pytest.mark.parametrize("resolution", RESOLUTIONS)
def test_tangent_rows_and_pole_rows(resolution: tuple[int, int]) -> None:
    """Caps whose top or bottom row is exactly tangent to a row, and caps reaching a pole."""
    h, _ = resolution
    d_theta = np.pi / (h - 1)
    for k in range(h):
        theta = np.pi / 2 - k * d_theta
        for offset in (0.5, 1.0, 2.0):
            alpha = offset * d_theta
            if alpha >= np.pi / 2:
                continue
            for dist in (1.0, 5.0):
                radius = dist * np.sin(alpha)  # the cap's top row is row k exactly
                centre = dist * unit(theta - alpha, 0.7)
                assert_same_image(centre[None, :], radius, resolution)


def test_the_fast_atan2_is_within_its_bound() -> None:
    """`_atan2` (row range and azimuth of a cap) stays within the 1.7e-6 rad its margins assume."""
    t = np.linspace(-np.pi, np.pi, 200_001)
    rng = np.random.default_rng(0)
    points = np.concatenate(
        [np.stack([np.sin(t), np.cos(t)], 1), rng.normal(size=(20_000, 2)) * 1e3,
         [[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [1e-300, 1.0], [-1.0, 1e-300]]]
    )
    fast = np.array([_atan2(y, x) for y, x in points])
    np.testing.assert_allclose(fast, np.arctan2(points[:, 0], points[:, 1]), rtol=0, atol=1.7e-6)
    assert _atan2(0.0, 0.0) == 0.0
