"""Visual controller (docs/model.md, section 3): what the acceleration means, and the edge rule."""

from __future__ import annotations

import numpy as np
import pytest

from visswarm_fly.core import render_observation, visual_acceleration
from visswarm_fly.core.frames import rz
from visswarm_fly.core.reference import pixel_angles, reference_acceleration

H, W = 181, 360
D_ALPHA = 2 * np.pi / W


def at(dist: float, theta_deg: float, phi_deg: float) -> np.ndarray:
    """A point at distance `dist` in direction (θ, φ) of L, degrees."""
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([dist * np.cos(t) * np.cos(p), dist * np.cos(t) * np.sin(p), dist * np.sin(t)])


def accel(centres: list[np.ndarray] | np.ndarray, response: str = "spherical") -> np.ndarray:
    return visual_acceleration(
        render_observation(np.asarray(centres).reshape(-1, 3)), response=response
    )


def pixel_direction(row: int, col: int) -> np.ndarray:
    theta, phi = pixel_angles((H, W))
    t, p = theta[row], phi[col]
    return np.array([np.cos(t) * np.cos(p), np.cos(t) * np.sin(p), np.sin(t)])


# ---------------------------------------------------------------- the image-level formula


def test_empty_image_gives_zero() -> None:
    np.testing.assert_array_equal(visual_acceleration(np.zeros((H, W), bool)), [0.0, 0.0, 0.0])


def test_a_single_lit_pixel_is_area_plus_edge_along_its_direction() -> None:
    image = np.zeros((H, W), bool)
    image[60, 100] = True
    d = pixel_direction(60, 100)
    w = np.cos(np.radians(30.0))  # row 60: θ = 30°
    expected = -80.0 * D_ALPHA**2 * d * w + 2.7 * D_ALPHA * d * w
    np.testing.assert_allclose(visual_acceleration(image), expected, rtol=1e-12)
    planar = visual_acceleration(image, response="planar")
    horizontal = np.array([d[0], d[1], 0.0]) / np.cos(np.radians(30.0))
    r_att = horizontal + np.array([0.0, 0.0, d[2]])
    expected_planar = -80.0 * D_ALPHA**2 * horizontal * w + 2.7 * D_ALPHA * r_att * w
    np.testing.assert_allclose(planar, expected_planar, rtol=1e-12)


def test_azimuth_wraps_so_a_full_band_has_edges_only_on_its_rims() -> None:
    band = np.zeros((H, W), bool)
    band[80:101] = True  # rows 80..100, all the way round: left/right neighbours are lit
    only_edges = visual_acceleration(band, s_rep=0.0, s_att=1.0)
    theta, _ = pixel_angles((H, W))
    rims = [80, 100]
    # Σ over a whole row of (cos θ cos φ, cos θ sin φ, sin θ) cos θ = (0, 0, w sin θ cos θ).
    z = sum(W * np.sin(theta[r]) * np.cos(theta[r]) for r in rims)
    np.testing.assert_allclose(only_edges, [0.0, 0.0, D_ALPHA * z], atol=1e-12)
    # Cut the band at the seam: columns 1 and w-1 become edges, on the +x side; the mirror
    # image of a cut at column 180.
    cut_seam, cut_middle = band.copy(), band.copy()
    cut_seam[:, 0] = False
    cut_middle[:, 180] = False
    a_seam, a_middle = visual_acceleration(cut_seam), visual_acceleration(cut_middle)
    np.testing.assert_allclose(a_seam, a_middle * [-1.0, 1.0, 1.0], rtol=1e-9, atol=1e-12)
    assert visual_acceleration(cut_seam, s_rep=0.0, s_att=1.0)[0] > 0.0


def test_rows_beyond_the_poles_do_not_count_as_dark() -> None:
    full = np.ones((H, W), bool)
    # No pixel of a fully lit image is an edge: the edge term vanishes exactly; the area
    # term cancels by symmetry.
    np.testing.assert_array_equal(visual_acceleration(full, s_rep=0.0, s_att=1.0), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(visual_acceleration(full), [0.0, 0.0, 0.0], atol=1e-12)
    # The northern hemisphere (rows 0..90): its only edges are row 90 (θ = 0 exactly, so
    # zero vertical weight sin θ cos θ). Row 0 counted as an edge would add 360 pixels of
    # weight cos θ(0) > 0 (~6e-17 each) to the vertical component.
    north = np.zeros((H, W), bool)
    north[:91] = True
    for response in ("spherical", "planar"):
        assert visual_acceleration(north, s_rep=0.0, s_att=1.0, response=response)[2] == 0.0


def test_any_truthy_image_and_bad_arguments() -> None:
    image = np.zeros((91, 180), np.uint8)
    image[40:45, 10:20] = 7
    np.testing.assert_allclose(
        visual_acceleration(image), reference_acceleration(image != 0), rtol=1e-9
    )
    with pytest.raises(ValueError, match="response"):
        visual_acceleration(image, response="cubic")
    with pytest.raises(ValueError, match="2-D"):
        visual_acceleration(np.zeros(10, bool))


# ---------------------------------------------------------------- what the model does


@pytest.mark.parametrize("response", ["spherical", "planar"])
@pytest.mark.parametrize(("theta_deg", "phi_deg"), [(0, 0), (0, 137), (20, 250), (-10, 300)])
def test_close_neighbour_repels_far_neighbour_attracts(
    response: str, theta_deg: float, phi_deg: float
) -> None:
    u = at(1.0, theta_deg, phi_deg)
    close = accel([at(1.5, theta_deg, phi_deg)], response)
    far = accel([at(25.0, theta_deg, phi_deg)], response)
    assert close @ u < 0.0 < far @ u
    if response == "spherical":  # and along the line to the neighbour
        for a in (close, far):
            assert np.linalg.norm(a - (a @ u) * u) < 0.05 * abs(a @ u)


def equilibrium_distance(theta_deg: float, phi_deg: float, response: str = "spherical") -> float:
    """Where the radial component of a pair's acceleration changes sign (first crossing)."""
    u = at(1.0, theta_deg, phi_deg)
    distances = np.arange(4.0, 20.0, 0.1)
    radial = np.array([accel([at(d, theta_deg, phi_deg)], response) @ u for d in distances])
    assert radial[0] < 0.0 < radial[-1]
    return float(distances[np.argmax(radial > 0.0)])


def test_a_pair_has_an_equilibrium_distance_in_every_direction() -> None:
    horizontal = equilibrium_distance(0.0, 0.0)
    assert 7.0 < horizontal < 11.0
    # Same elevation, another azimuth: the same up to the grid (exactly, at multiples of 90°).
    assert equilibrium_distance(0.0, 90.0) == horizontal
    assert equilibrium_distance(0.0, 211.0) == pytest.approx(horizontal, abs=0.3)
    assert equilibrium_distance(90.0, 0.0) == equilibrium_distance(-90.0, 0.0)
    # Other elevations: the edge count of a silhouette depends on where it sits on the pixel
    # grid (columns shrink as cos θ), so at 181×360 it grows by up to ~35% toward the poles.
    for theta_deg, phi_deg in [(90, 0), (45, 30), (-30, 200), (60, 290), (-75, 97)]:
        ratio = equilibrium_distance(theta_deg, phi_deg) / horizontal
        assert 0.95 < ratio < 1.4


def test_planar_has_no_vertical_repulsion() -> None:
    for dist in (1.0, 2.0, 5.0):
        above = accel([at(dist, 70.0, 30.0)], "planar")
        below = accel([at(dist, -70.0, 30.0)], "planar")
        assert above[2] > 0.0 > below[2]  # always pulled toward the neighbour's altitude
        repulsion_only = visual_acceleration(
            render_observation([at(dist, 70.0, 30.0)]), s_rep=80.0, s_att=0.0, response="planar"
        )
        assert repulsion_only[2] == 0.0
    spherical_above = accel([at(1.0, 70.0, 30.0)], "spherical")
    assert spherical_above[2] < 0.0  # whereas spherical pushes away, down


@pytest.mark.parametrize("response", ["spherical", "planar"])
def test_symmetric_neighbour_sets_give_nearly_zero(response: str) -> None:
    single = np.linalg.norm(accel([at(3.0, 0.0, 0.0)], response))
    axes = [at(3.0, 0, 0), at(3.0, 0, 90), at(3.0, 0, 180), at(3.0, 0, 270),
            at(3.0, 90, 0), at(3.0, -90, 0)]
    ring = [at(6.0, 0.0, 45.0 * k) for k in range(8)]
    for centres in (axes, ring):
        assert np.linalg.norm(accel(centres, response)) < 1e-9 * single


@pytest.mark.parametrize("response", ["spherical", "planar"])
def test_rotating_every_neighbour_about_z_rotates_the_output(response: str) -> None:
    rng = np.random.default_rng(3)
    centres = rng.uniform(-6.0, 6.0, size=(6, 3))
    centres = centres[np.linalg.norm(centres, axis=1) > 1.0]
    base = accel(centres, response)
    scale = np.linalg.norm(base)
    # Multiples of the pixel angle (1°) shift the image by whole columns: equal to rounding.
    # Other angles move silhouettes against the grid: equal within discretisation.
    for degrees, tolerance in [
        (90.0, 1e-9),
        (180.0, 1e-9),
        (37.0, 1e-9),
        (123.0, 1e-9),
        (17.3, 0.05),
    ]:
        rotation = rz(np.radians(degrees))
        rotated = accel(centres @ rotation.T, response)
        assert np.linalg.norm(rotated - rotation @ base) <= tolerance * scale + 1e-12, degrees
