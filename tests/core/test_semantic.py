# Over 400 lines: the kernel-vs-reference cases and each class's law share their fixtures.
"""The semantic observation (core/semantic.py): the fast kernel against the direct reference
(visswarm_fly/core/reference_semantic.py) pixel for pixel, the peers-only invariants (today's image
and a_vis bit for bit), and each class's law."""

from __future__ import annotations

import dataclasses
import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from visswarm_fly.core import render_observation, visual_acceleration
from visswarm_fly.core.observation import neighbours_in_view
from visswarm_fly.core.params import (
    DEFAULT_CLASS_RESPONSES,
    OBSTACLE_RESPONSE,
    OUTSIDER_RESPONSE,
    ClassResponse,
    ObservationConfig,
)
from visswarm_fly.core.reference_semantic import reference_semantic, reference_semantic_depth
from visswarm_fly.core.semantic import (
    outsiders_in_view,
    render_semantic,
    semantic_acceleration,
)

Scene = dict[str, object]
NO_CYL, NO_BOX, NO_SPH = np.zeros((0, 5)), np.zeros((0, 6)), np.zeros((0, 4))


def scene(
    peers: object = (), outsiders: object = (), radii: object = (), cylinders: object = NO_CYL,
    boxes: object = NO_BOX, spheres: object = NO_SPH, position: object = (0.0, 0.0, 0.0),
    heading: float = 0.0, cut: float | None = None, radius: float = 0.5,
    resolution: tuple[int, int] = (181, 360),
) -> Scene:
    return dict(
        peers=np.asarray(peers, float).reshape(-1, 3),
        radius=radius,
        outsiders=np.asarray(outsiders, float).reshape(-1, 3),
        radii=np.asarray(radii, float).reshape(-1),
        cylinders=np.asarray(cylinders, float).reshape(-1, 5),
        boxes=np.asarray(boxes, float).reshape(-1, 6),
        spheres=np.asarray(spheres, float).reshape(-1, 4),
        position=np.asarray(position, float),
        heading=heading,
        cut=cut,
        resolution=resolution,
    )


def random_scene(seed: int) -> Scene:
    """Peers, outsiders, poles, boxes and spheres around an observer below, among or above
    them, any heading, with or without a range cut."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-20.0, 20.0, 3)
    p[2] = [rng.uniform(-5.0, 0.0), rng.uniform(0.0, 15.0), rng.uniform(15.0, 40.0)][seed % 3]
    nc, nb, ns = rng.integers(0, 8), rng.integers(0, 4), rng.integers(0, 4)
    cyl = np.column_stack(
        [
            p[0] + rng.uniform(-25, 25, nc),
            p[1] + rng.uniform(-25, 25, nc),
            rng.uniform(0.1, 2, nc),
            rng.uniform(-3, 5, nc),
            rng.uniform(6, 30, nc),
        ]
    )
    lo = np.column_stack([p[:2] + rng.uniform(-30, 30, (nb, 2)), rng.uniform(-2, 10, nb)])
    outs = rng.uniform(-25, 25, (rng.integers(0, 4), 3))
    return scene(
        peers=rng.uniform(-25, 25, (rng.integers(0, 25), 3)),
        outsiders=outs,
        radii=rng.uniform(0.2, 3.0, len(outs)),
        cylinders=cyl,
        boxes=np.column_stack([lo, lo + rng.uniform(0.5, 20, (nb, 3))]),
        spheres=np.column_stack([p + rng.uniform(-25, 25, (ns, 3)), rng.uniform(0.3, 4, ns)]),
        position=p,
        heading=float(rng.uniform(-7.0, 7.0)),
        cut=None if rng.random() < 0.4 else float(rng.uniform(3.0, 40.0)),
    )


def aligned_scene(seed: int) -> Scene:
    """Degenerate geometry: integer coordinates, poles on pixel azimuths, caps and faces level
    with the observer, headings on the column grid, several resolutions."""
    rng = np.random.default_rng(500 + seed)
    h, w = [(181, 360), (91, 180), (37, 50), (20, 33)][seed % 4]
    k = int(rng.integers(0, w))
    psi = [0.0, math.pi / 2, math.pi, 2 * math.pi * k / w, float(rng.uniform(-4, 4))][seed % 5]
    p = np.round(rng.uniform(-5, 5, 3))
    cyl = []
    for _ in range(rng.integers(1, 6)):
        d, az = float(rng.integers(1, 15)), 2 * math.pi * int(rng.integers(0, w)) / w + psi
        bottom = p[2] + [-3.0, 0.0, 1.0][int(rng.integers(0, 3))]
        top = max(p[2] + [0.0, 2.0, 5.0][int(rng.integers(0, 3))], bottom + 1.0)
        radius = [0.25, 0.5, 1.0, 2.0][int(rng.integers(0, 4))]
        cyl.append([p[0] + d * math.cos(az), p[1] + d * math.sin(az), radius, bottom, top])
    lo = p + rng.integers(-6, 6, (int(rng.integers(0, 4)), 3))
    centres = p + rng.integers(-5, 5, (int(rng.integers(0, 3)), 3))
    outs = rng.integers(-8, 8, (int(rng.integers(0, 3)), 3))
    return scene(
        peers=rng.integers(-8, 8, (int(rng.integers(0, 10)), 3)),
        outsiders=outs,
        radii=np.ones(len(outs)),
        cylinders=cyl,
        boxes=np.column_stack([lo, lo + rng.integers(1, 6, (len(lo), 3))]),
        spheres=np.column_stack([centres, np.full(len(centres), 1.0)]),
        position=p,
        heading=psi,
        cut=[None, 5.0, 3.0, 10.0][seed % 4],
        resolution=(h, w),
    )


POLE = [0.0, 0.0, 0.4, 0.0, 15.0]
# Inside obstacles, on their surfaces and caps, rays grazing caps and faces, ties.
SPECIAL: dict[str, Scene] = {
    "inside a pole": scene(cylinders=[POLE], position=(0.1, 0.0, 5.0), peers=[[3, 0, 0]]),
    "on a pole's side": scene(cylinders=[POLE], position=(0.4, 0.0, 5.0), heading=1.0),
    "at a pole's top": scene(cylinders=[POLE, [6, 1, 0.5, 0, 15]], position=(0.0, 0.0, 15.0)),
    "over a pole": scene(cylinders=[POLE], position=(0.2, 0.1, 20.0), heading=0.3),
    "under a floating pole": scene(cylinders=[[0, 0, 2, 5, 9]], position=(0.5, 0.5, 0.0)),
    "level with a cap": scene(
        cylinders=[[5, 0, 1, 0, 10], [-4, 3, 1, 10, 20]], position=(0, 0, 10.0), heading=0.7
    ),
    "inside a box": scene(
        boxes=[[-2, -3, 0, 4, 5, 6]], position=(1, 1, 2), outsiders=[[2, 0, 0]], radii=[0.5]
    ),
    "on a box face": scene(boxes=[[0, -3, 0, 4, 5, 6]], position=(0, 1, 2), heading=0.5),
    "on a box edge and level with its roof": scene(boxes=[[0, 0, 0, 4, 5, 6]], position=(0, 0, 6)),
    "beside and above boxes": scene(
        boxes=[[3, -1, 0, 5, 1, 4], [-10, 8, 0, 10, 9, 30]],
        position=(0, 0, 12),
        heading=-2.0,
        peers=[[4, 0, -8]],
    ),
    "inside an obstacle sphere": scene(spheres=[[0, 0, 5, 2]], position=(0.5, 0, 5.5), heading=2.0),
    "inside a peer and an outsider": scene(
        peers=[[0.2, 0, 0]], outsiders=[[0, 0.3, 0.1]], radii=[1.0], cylinders=[[3, 0, 0.5, -5, 5]]
    ),
    "equal spheres of every class (ties)": scene(
        peers=[[5, 0, 0]],
        outsiders=[[5, 0, 0], [0, 5, 0]],
        radii=[0.5, 1.0],
        spheres=[[5, 0, 0, 0.5], [0, 5, 0, 1.0]],
    ),
    "range through a pole forest": scene(
        cylinders=[
            [x, y, 0.3, 0, 30]
            for x in range(-20, 25, 10)
            for y in range(-20, 25, 10)
            if (x, y) != (0, 0)
        ],
        position=(1, 2, 6),
        cut=15.0,
        heading=0.2,
    ),
    "range exactly at a face": scene(boxes=[[5, -2, -2, 6, 2, 2]], cut=5.0),
    "small image": scene(
        cylinders=[[4, 1, 0.5, -1, 3]],
        boxes=[[-6, -6, -2, -4, 6, 2]],
        peers=[[0, 3, 0]],
        resolution=(20, 33),
        heading=0.4,
    ),
    "two rows": scene(boxes=[[-1, -1, -5, 1, 1, -1]], peers=[[0, 0, 3]], resolution=(2, 8)),
}


def draw(s: Scene, depth: np.ndarray | None = None) -> np.ndarray:
    obstacles = SimpleNamespace(cylinders=s["cylinders"], boxes=s["boxes"], spheres=s["spheres"])
    return render_semantic(
        s["peers"],
        s["radius"],
        s["outsiders"],
        s["radii"],
        obstacles,
        s["position"],
        s["heading"],
        s["cut"],
        s["resolution"],
        depth,
    )


def reference(s: Scene) -> np.ndarray:
    return reference_semantic(
        s["peers"],
        s["radius"],
        s["outsiders"],
        s["radii"],
        s["cylinders"],
        s["boxes"],
        s["spheres"],
        s["position"],
        s["heading"],
        s["cut"],
        s["resolution"],
    )


def assert_exact(s: Scene) -> np.ndarray:
    """The fast image equals the reference's, and so do the hit distances of its obstacle
    pixels (the depth the near law reads), bit for bit; the image is the same either way."""
    h, w = s["resolution"]  # type: ignore[misc]
    depth = np.full((h, w), -1.0)
    image = draw(s, depth)
    want, want_depth = reference_semantic_depth(*reference_args(s))
    np.testing.assert_array_equal(image, want)
    np.testing.assert_array_equal(draw(s), want)
    shown = image == 2
    assert depth[shown].tobytes() == want_depth[shown].tobytes()
    assert (depth[~shown] == -1.0).all()  # other pixels untouched
    return image


def reference_args(s: Scene) -> tuple[object, ...]:
    keys = "peers radius outsiders radii cylinders boxes spheres position heading cut resolution"
    return tuple(s[k] for k in keys.split())


@pytest.mark.parametrize("seed", range(64))
def test_fast_equals_reference_on_random_scenes(seed: int) -> None:
    assert_exact(random_scene(seed))


@pytest.mark.parametrize("seed", range(16))
def test_fast_equals_reference_on_aligned_scenes(seed: int) -> None:
    assert_exact(aligned_scene(seed))


@pytest.mark.parametrize("name", SPECIAL)
def test_fast_equals_reference_on_special_scenes(name: str) -> None:
    assert assert_exact(SPECIAL[name]).any()


def test_the_scenes_show_every_class() -> None:
    counts = sum(np.bincount(draw(random_scene(i)).ravel(), minlength=4) for i in range(12))
    assert all(counts[1:] > 500)


def test_inside_an_obstacle_everything_is_that_obstacle() -> None:
    assert (draw(SPECIAL["inside a pole"]) == 2).all()
    assert (draw(SPECIAL["inside a box"]) == 2).all()


def test_ties_go_to_the_lower_class() -> None:
    image = draw(SPECIAL["equal spheres of every class (ties)"])
    assert (image[:, :20] != 3).all() and (image[:, :20] != 2).all()  # peer over both at +x
    assert (image == 1).any() and (image == 2).any() and not (image == 3).any()


@pytest.mark.parametrize("seed", range(40))
def test_without_a_world_the_image_is_todays(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    peers = rng.uniform(-15, 15, (rng.integers(0, 30), 3))
    radius = float(rng.uniform(0.1, 2.0))
    today = render_observation(peers, radius)
    np.testing.assert_array_equal(render_semantic(peers, radius), today)
    # The kernel path itself: an obstacle beyond the range draws nothing and hides nothing.
    far = SimpleNamespace(
        cylinders=[[500.0, 0.0, 1.0, -100.0, 100.0]], boxes=NO_BOX, spheres=[[0.0, 0.0, 900.0, 1.0]]
    )
    kernel = render_semantic(peers, radius, None, None, far, (0, 0, 0), float(seed), 30.0)
    np.testing.assert_array_equal(kernel, today)


@pytest.mark.parametrize("response", ["spherical", "planar"])
def test_peers_only_response_is_todays_bit_for_bit(response: str) -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        image = render_semantic(rng.uniform(-12, 12, (rng.integers(1, 25), 3)), 0.5)
        a = semantic_acceleration(image, 80.0, 2.7, response, OBSTACLE_RESPONSE, OUTSIDER_RESPONSE)
        today = visual_acceleration(image.astype(bool), 80.0, 2.7, response)
        assert a.tobytes() == today.tobytes()


def test_the_area_law_is_the_peers_law_with_the_class_gains() -> None:
    s = random_scene(3)
    image = draw(s)
    area = ClassResponse(s_rep=33.0, s_att=1.5, law="area")
    a = semantic_acceleration(image, 80.0, 2.7, "planar", area, area)
    want = (
        visual_acceleration(image == 1, 80.0, 2.7, "planar")
        + visual_acceleration(image == 2, 33.0, 1.5, "planar")
        + visual_acceleration(image == 3, 33.0, 1.5, "planar")
    )
    np.testing.assert_allclose(a, want, rtol=1e-12, atol=1e-12)
    peers_only = semantic_acceleration(image, 80.0, 2.7, "planar", None, None)
    np.testing.assert_array_equal(peers_only, visual_acceleration(image == 1, 80.0, 2.7, "planar"))


# The width law as first shipped (obstacle default until the near law).
WIDTH = ClassResponse(s_rep=110.0, s_att=0.0, range=30.0, law="width")


def push(
    cylinders: object = NO_CYL, boxes: object = NO_BOX, cls: ClassResponse = WIDTH,
    heading: float = 0.0, position: object = (0.0, 0.0, 5.0),
) -> np.ndarray:
    """The push (L) of `cls` on an observer at `position` (W) among these obstacles."""
    world = SimpleNamespace(
        cylinders=np.asarray(cylinders, float).reshape(-1, 5),
        boxes=np.asarray(boxes, float).reshape(-1, 6),
        spheres=NO_SPH,
    )
    depth = np.empty((181, 360))
    image = render_semantic(
        np.zeros((0, 3)), 0.5, None, None, world, position, heading, cls.range, (181, 360), depth
    )
    return semantic_acceleration(image, 80.0, 2.7, "spherical", cls, None, depth)


def pole_push(
    distance: float, radius: float = 0.3, heading: float = 0.0, cls: ClassResponse = WIDTH
) -> np.ndarray:
    """The push (L) of one pole whose surface is `distance` m straight ahead (in L)."""
    d = distance + (radius if cls.law == "near" else 0.0)
    pole = [d * math.cos(heading), d * math.sin(heading), radius, 0.0, 15.0]
    return push(cylinders=[pole], cls=cls, heading=heading)


def test_the_width_law_pushes_away_hard_near_and_softly_far() -> None:
    near, far = pole_push(2.0), pole_push(10.0)
    assert 2.0 < -near[0] < 4.0 and abs(near[1]) < 1e-9 and near[2] == 0.0
    assert 0.0 < -far[0] < 0.05
    pushes = [-pole_push(d)[0] for d in (2.0, 3.0, 5.0, 10.0, 20.0)]
    assert pushes == sorted(pushes, reverse=True)


def test_the_width_law_turns_with_the_heading_and_joins_runs_over_the_seam() -> None:
    # A pole straight ahead is at φ = 0 in L whatever the heading: its run crosses the seam
    # (columns w-k..w-1 and 0..k), which must count as one run, not two.
    ahead = pole_push(2.0)
    for heading in (1.0, -2.5, 4.0):
        np.testing.assert_allclose(pole_push(2.0, heading=heading), ahead, rtol=1e-6, atol=1e-9)
    image = np.zeros((181, 360), dtype=np.uint8)
    image[80:101, 350:] = 2
    image[80:101, :10] = 2  # one run of 20 columns centred on φ = -0.5 column
    a = semantic_acceleration(image, 80.0, 2.7, "spherical", WIDTH, None)
    w = 20 * 2 * math.pi / 360
    expect = WIDTH.s_rep * w**3
    np.testing.assert_allclose(-a[0], expect * math.cos(math.pi / 360), rtol=1e-12)
    image[80:101, :] = 2  # whole rows push nothing
    assert not semantic_acceleration(image, 80.0, 2.7, "spherical", WIDTH, None).any()


def test_the_width_law_counts_only_the_band() -> None:
    image = np.zeros((181, 360), dtype=np.uint8)
    image[:70, 100:110] = 2  # far above the band
    assert not semantic_acceleration(image, 80.0, 2.7, "spherical", WIDTH, None).any()
    wide = dataclasses.replace(WIDTH, band=math.radians(30.0))
    assert semantic_acceleration(image, 80.0, 2.7, "spherical", wide, None).any()


NEAR = OBSTACLE_RESPONSE  # the obstacle default: the near law


def test_the_near_law_sums_its_band_pixels_by_their_depth() -> None:
    image = np.zeros((181, 360), dtype=np.uint8)
    image[:, 350:] = 2
    image[:, :10] = 2  # 20 columns about φ = 0, in every row: only the band's count
    depth = np.tile(np.linspace(1.0, 40.0, 360), (181, 1))
    a = semantic_acceleration(image, 80.0, 2.7, "spherical", NEAR, None, depth)
    cols = np.r_[350:360, 0:10]
    phi = 2 * math.pi * cols / 360
    g = np.maximum(1.0 / depth[0, cols] - 1.0 / NEAR.range, 0.0) ** NEAR.exponent  # type: ignore[operator]
    scale = NEAR.s_rep * 2 * math.pi / 360
    np.testing.assert_allclose(a[:2], -scale * np.array([g @ np.cos(phi), g @ np.sin(phi)]),
                               rtol=1e-12)
    assert a[2] == 0.0
    image[:70] = 0  # rows above the band push nothing
    np.testing.assert_array_equal(
        semantic_acceleration(image, 80.0, 2.7, "spherical", NEAR, None, depth), a
    )


def test_the_near_law_looks_ahead_by_the_closing_speed() -> None:
    image = np.zeros((181, 360), dtype=np.uint8)
    image[80:101, 180] = 2  # behind (φ = π), 4 m away
    depth = np.full((181, 360), 4.0)

    def a(cls: ClassResponse, velocity: tuple[float, float], t: float = 4.0) -> np.ndarray:
        return semantic_acceleration(image, 80.0, 2.7, "planar", cls, None, depth * t / 4.0,
                                     velocity)

    assert NEAR.lookahead > 0.0
    still = dataclasses.replace(NEAR, lookahead=0.0)
    nearer = 4.0 - 2.0 * NEAR.lookahead  # closing at 2 m/s
    np.testing.assert_array_equal(a(NEAR, (-2.0, 0.0)), a(still, (0.0, 0.0), nearer))
    np.testing.assert_array_equal(a(NEAR, (2.0, 0.0)), a(still, (0.0, 0.0)))  # moving away
    np.testing.assert_array_equal(a(NEAR, (0.0, 0.0)), a(still, (0.0, 0.0)))
    assert a(NEAR, (-2.0, 0.0))[0] > 5 * a(NEAR, (0.0, 0.0))[0] > 0.0


def test_the_near_law_pushes_by_nearness_not_by_size() -> None:
    pushes = [-pole_push(d, cls=NEAR)[0] for d in (1.0, 2.0, 3.0, 5.0, 10.0, 20.0)]
    assert pushes == sorted(pushes, reverse=True)
    assert 1.0 < pushes[1] < 6.0 and pushes[4] < 0.02 and pushes[5] < 1e-4
    for d in (2.0, 5.0, 10.0):  # a wall 20 m or 200 m wide: the same push
        narrow = push(boxes=[[d, -10, 0, d + 10, 10, 20]], cls=NEAR)
        wide = push(boxes=[[d, -100, 0, d + 10, 100, 20]], cls=NEAR)
        np.testing.assert_allclose(wide[0], narrow[0], rtol=0.05)
    assert -push(boxes=[[20, -100, 0, 30, 100, 20]], cls=NEAR)[0] < 0.01  # far walls: weak


def test_the_near_law_centres_an_agent_in_a_gap() -> None:
    gap = [[40, -15, 0, 50, -5, 20], [40, 5, 0, 50, 15, 20]]  # 10 m wide, along x
    centre = push(boxes=gap, cls=NEAR, position=(45, 0, 10))
    assert abs(centre[0]) < 1e-9 and abs(centre[1]) < 1e-9
    off = [push(boxes=gap, cls=NEAR, position=(45, y, 10))[1] for y in (1.0, 2.0, 3.0, 4.0)]
    assert all(b < a < 0.0 for a, b in itertools.pairwise(off))  # back to the middle
    ahead = push(boxes=gap, cls=NEAR, position=(30, 0, 10))  # the way in is open
    assert -0.1 < ahead[0] < 0.0 and abs(ahead[1]) < 1e-9


def test_the_near_law_needs_the_depth_and_obstacles() -> None:
    image = np.zeros((181, 360), dtype=np.uint8)
    assert not semantic_acceleration(image, 80.0, 2.7, "spherical", NEAR, None).any()
    image[90, 0] = 2
    with pytest.raises(ValueError, match="depth"):
        semantic_acceleration(image, 80.0, 2.7, "spherical", NEAR, None)
    with pytest.raises(ValueError, match="obstacles only"):
        semantic_acceleration(image, 80.0, 2.7, "spherical", None, NEAR)


def test_obstacles_beyond_the_range_are_cut_per_pixel() -> None:
    s = SPECIAL["range through a pole forest"]
    assert 0 < (draw(s) == 2).sum() < (draw({**s, "cut": None}) == 2).sum()


def test_outsiders_are_filtered_like_peers() -> None:
    rng = np.random.default_rng(5)
    offsets = rng.uniform(-80, 80, (40, 3))
    radii = rng.uniform(0.5, 2.0, 40)
    cfg = dataclasses.replace(OUTSIDER_RESPONSE, blind_spots="vertical", noise_std=0.3)
    centres, kept = outsiders_in_view(offsets, radii, cfg, np.random.default_rng(9))
    want = neighbours_in_view(
        offsets,
        ObservationConfig(range=cfg.range, blind_spots="vertical", noise_std=0.3),
        np.random.default_rng(9),
    )
    np.testing.assert_array_equal(centres, want)
    assert len(kept) == len(centres) and set(kept) <= set(radii)


def test_class_defaults() -> None:
    assert DEFAULT_CLASS_RESPONSES["obstacle"].law == "near"
    assert DEFAULT_CLASS_RESPONSES["outsider"].law == "area"
    assert ObservationConfig().obstacle is None and ObservationConfig().outsider is None


def test_bad_input_is_refused() -> None:
    pole = SimpleNamespace(cylinders=[POLE], boxes=NO_BOX, spheres=NO_SPH)
    with pytest.raises(ValueError):
        render_semantic(np.zeros((0, 3)), -1.0)
    with pytest.raises(ValueError):
        render_semantic(np.zeros((0, 3)), 0.5, [[1.0, 0.0, 0.0]], [1.0, 2.0])
    with pytest.raises(ValueError):
        render_semantic(np.zeros((0, 3)), 0.5, None, None, pole, (0.0, np.nan, 0.0))
    with pytest.raises(ValueError):
        bad = SimpleNamespace(cylinders=[[0.0, 0.0, 1.0, 0.0]], boxes=NO_BOX, spheres=NO_SPH)
        render_semantic(np.zeros((0, 3)), 0.5, None, None, bad)
    with pytest.raises(ValueError):
        render_semantic(np.zeros((0, 3)), 0.5, None, None, pole, (1, 1, 1), 0.0, -1.0)
    image = np.zeros((181, 360), dtype=np.uint8)
    with pytest.raises(ValueError):
        semantic_acceleration(image, 80.0, 2.7, "spherical", ClassResponse(law="nope"), None)  # type: ignore[arg-type]
