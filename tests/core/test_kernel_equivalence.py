"""The fast kernels against the direct reference (visswarm_fly/core/reference.py).

The image must be bit-identical pixel for pixel; the acceleration must equal the
reference acceleration of the reference image to ~1e-9 relative (only the summation
order differs); the fused batch must equal render + react agent by agent.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visswarm_fly.core import kernels, render_observation, visual_acceleration
from visswarm_fly.core.reference import reference_acceleration, reference_render
from visswarm_fly.core.visual import visual_accelerations_batch

RESOLUTIONS = [(181, 360), (91, 180), (37, 50), (20, 33)]


def assert_same_acceleration(fast: np.ndarray, ref: np.ndarray, image: np.ndarray) -> None:
    """Equal to 1e-9 of the sum of the term magnitudes (cancellation makes a pure rtol unfair)."""
    w = image.shape[1]
    d_alpha = 2 * np.pi / w
    scale = 80.0 * d_alpha**2 * image.sum() + 2.7 * d_alpha * image.sum() + 1e-300
    np.testing.assert_allclose(fast, ref, rtol=1e-9, atol=1e-9 * scale)


@st.composite
def neighbour_sets(draw: st.DrawFn) -> tuple[np.ndarray, float]:
    """Neighbour centres (N, 3) in L of every hard kind, and a sphere radius."""
    radius = draw(st.sampled_from([0.5, 0.5, 0.3, 1.0, 0.05]))
    n = draw(st.integers(0, 8))
    rows = []
    for _ in range(n):
        kind = draw(st.sampled_from(["any", "seam", "pole", "close", "inside", "far"]))
        theta = draw(st.floats(-np.pi / 2, np.pi / 2))
        phi = draw(st.floats(0.0, 2 * np.pi))
        dist = draw(st.floats(0.6, 20.0)) * radius / 0.5
        if kind == "seam":
            phi = draw(st.floats(-0.15, 0.15))
        elif kind == "pole":
            theta = draw(st.sampled_from([1.0, -1.0])) * draw(st.floats(np.pi / 2 - 0.3, np.pi / 2))
        elif kind == "close":
            dist = radius * draw(st.floats(1.0, 2.0))
        elif kind == "inside":
            dist = radius * draw(st.floats(0.0, 1.0))
        elif kind == "far":
            dist = draw(st.floats(20.0, 500.0))
        rows.append(
            [dist * np.cos(theta) * np.cos(phi), dist * np.cos(theta) * np.sin(phi),
             dist * np.sin(theta)]
        )
    if n and draw(st.booleans()):  # an overlapping pair: a copy of the first, nudged
        nudge = np.array(draw(st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3))) * radius
        rows.append(list(np.array(rows[0]) + nudge))
    return np.array(rows, dtype=np.float64).reshape(-1, 3), radius


@settings(max_examples=100)
@given(neighbour_sets(), st.sampled_from(RESOLUTIONS), st.sampled_from(["spherical", "planar"]))
def test_fast_equals_reference(
    case: tuple[np.ndarray, float], resolution: tuple[int, int], response: str
) -> None:
    centres, radius = case
    ref_image = reference_render(centres, radius, resolution)
    image = render_observation(centres, radius, resolution)
    assert image.shape == resolution and image.dtype == np.bool_
    mismatch = np.argwhere(image != ref_image)
    assert mismatch.size == 0, f"pixels differ at {mismatch[:5].tolist()}"
    ref_a = reference_acceleration(ref_image, 80.0, 2.7, response)
    assert_same_acceleration(visual_acceleration(image, 80.0, 2.7, response), ref_a, ref_image)
    starts = np.array([0, len(centres)], dtype=np.int64)
    fused = visual_accelerations_batch(centres, starts, radius, resolution, 80.0, 2.7, response)
    assert_same_acceleration(fused[0], ref_a, ref_image)


@settings(max_examples=30)
@given(
    st.lists(neighbour_sets(), min_size=1, max_size=9),
    st.sampled_from(RESOLUTIONS),
    st.sampled_from(["spherical", "planar"]),
)
def test_batch_equals_one_agent_at_a_time(
    cases: list[tuple[np.ndarray, float]], resolution: tuple[int, int], response: str
) -> None:
    """Serial (N < 4) and parallel (N >= 4) batches: agent i == render + react of its rows."""
    radius = cases[0][1]
    blocks = [centres for centres, _ in cases]
    offsets = np.concatenate(blocks)
    starts = np.concatenate([[0], np.cumsum([len(b) for b in blocks])]).astype(np.int64)
    batch = visual_accelerations_batch(offsets, starts, radius, resolution, 80.0, 2.7, response)
    assert batch.shape == (len(blocks), 3)
    for i, centres in enumerate(blocks):
        image = render_observation(centres, radius, resolution)
        single = visual_acceleration(image, 80.0, 2.7, response)
        assert_same_acceleration(batch[i], single, image)
    assert kernels.SCRATCH.is_clear()  # every scratch image is all-zero again


def test_batch_edge_cases() -> None:
    empty = visual_accelerations_batch(
        np.zeros((0, 3)), np.array([0, 0, 0]), 0.5, (181, 360), 80.0, 2.7, "spherical"
    )
    np.testing.assert_array_equal(empty, np.zeros((2, 3)))
    none = visual_accelerations_batch(
        np.zeros((0, 3)), np.array([0]), 0.5, (181, 360), 80.0, 2.7, "spherical"
    )
    assert none.shape == (0, 3)
    offsets = np.array([[3.0, 0.0, 0.0], [0.0, 4.0, 0.0]])
    with pytest.raises(ValueError, match="starts"):
        visual_accelerations_batch(offsets, np.array([0, 3]), 0.5, (181, 360), 80, 2.7, "planar")
    with pytest.raises(ValueError, match="starts"):
        visual_accelerations_batch(
            offsets, np.array([0, 2, 1, 2]), 0.5, (91, 180), 80, 2.7, "planar"
        )
    with pytest.raises(ValueError, match="response"):
        visual_accelerations_batch(offsets, np.array([0, 2]), 0.5, (91, 180), 80, 2.7, "flat")


@pytest.mark.parametrize("resolution", RESOLUTIONS)
def test_tangent_and_pixel_aligned_neighbours(resolution: tuple[int, int]) -> None:
    """Centres exactly on pixel directions, rims passing exactly through pixels, R = 0."""
    h, w = resolution
    picks = np.linspace(0, 1, 7)  # incl. both poles and the seam column
    rows, cols = np.meshgrid(
        np.unique(np.round(picks * (h - 1))), np.unique(np.round(picks * (w - 1))), indexing="ij"
    )
    theta = np.pi / 2 - np.pi * rows.ravel() / (h - 1)
    phi = 2 * np.pi * cols.ravel() / w
    units = np.stack([np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), np.sin(theta)], 1)
    for radius, dist in [(0.0, 5.0), (0.5, 0.5), (0.5, 0.5000001), (1.0, 1.0 / np.sin(np.pi / w))]:
        for centre in units * dist:
            image = render_observation([centre], radius, resolution)
            np.testing.assert_array_equal(image, reference_render([centre], radius, resolution))
