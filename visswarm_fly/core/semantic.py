"""The semantic observation: peers, obstacles and outsiders in one image, one law per class.

`render_semantic` draws a uint8 image (h, w) of class codes (0 nothing, 1 peer, 2 obstacle,
3 outsider): each pixel shows the NEAREST surface its ray hits (ties: the lower code).
Peers and outsiders are spheres given in the observer's frame L (already filtered by range,
blind spots and noise: `observation.neighbours_in_view`, `outsiders_in_view`); obstacles
(vertical cylinders, axis-aligned boxes, spheres) are given in W with the observer's
position p (W, m) and heading ψ (rad), and are cut per pixel at `obstacle_range` (m along
the ray). `semantic_acceleration` answers each class with its own law (docs/model.md,
"Obstacles and outsiders"): peers exactly as `visual.visual_acceleration`, "area" the same
law with the class's gains, "width" a horizontal push per silhouette run near the horizon,
"near" (obstacles only) a horizontal push per pixel near the horizon that falls steeply with
the pixel's hit distance (the renderer's `depth`) and the observer's speed toward it (the
laws: `semantic_laws`; the drawing: `kernels_semantic_draw`).
Output in L, m/s². Pixel (r, c): θ = π/2 - π r/(h-1), φ = 2π c/w, as `kernels.pixel_tables`.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core import kernels, kernels_semantic_draw
from visswarm_fly.core.observation import (
    _UVDAR_GAPS_ARRAY,
    VERTICAL_LIMIT,
    add_position_noise,
    as_centres,
    check_resolution,
    render_observation,
)
from visswarm_fly.core.params import ClassResponse
from visswarm_fly.core.semantic_laws import half_columns, law_table, respond
from visswarm_fly.core.visual import response_code

PEER, OBSTACLE, OUTSIDER = 1, 2, 3


class ObstacleArraysLike(Protocol):
    """Obstacles in W as float64 arrays: cylinders (K, 5) [cx, cy, radius, bottom, top],
    boxes (K, 6) [min_x, min_y, min_z, max_x, max_y, max_z], spheres (K, 4) [cx, cy, cz, r]."""

    @property
    def cylinders(self) -> NDArray[np.float64]: ...
    @property
    def boxes(self) -> NDArray[np.float64]: ...
    @property
    def spheres(self) -> NDArray[np.float64]: ...


@lru_cache(maxsize=16)
def semantic_tables(h: int, w: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """rows (3, h): cos θ, sin θ, tan θ = sin θ / cos θ; cols (2, w): cos φ, sin φ (shared,
    read-only: the kernel copies cols into its own (4, w) table)."""
    sin_t, cos_t, cos_p, sin_p = kernels.pixel_tables(h, w)
    rows = np.ascontiguousarray(np.stack([cos_t, sin_t, sin_t / cos_t]))
    cols = np.ascontiguousarray(np.stack([cos_p, sin_p]))
    rows.flags.writeable = False
    cols.flags.writeable = False
    return rows, cols


def _rows(a: ArrayLike | None, width: int, name: str) -> NDArray[np.float64]:
    """a as C-contiguous float64 rows of `width` numbers (finiteness: checked by the kernel)."""
    if a is None:
        return _EMPTY[width]
    if (
        isinstance(a, np.ndarray)
        and a.dtype == np.float64
        and a.ndim == 2
        and (a.shape[1] == width and a.flags.c_contiguous)
    ):
        return a
    out = np.ascontiguousarray(a, dtype=np.float64)
    if out.size == 0:
        return _EMPTY[width]
    if out.ndim != 2 or out.shape[1] != width:
        raise ValueError(f"{name} must be rows of {width} numbers, got shape {out.shape}")
    return out


_EMPTY = {n: np.zeros((0, n)) for n in (3, 4, 5, 6)}
_NO_RADII = np.zeros(0)
_OWNER: dict[int, NDArray[np.int32]] = {}


def render_semantic(
    peers_local: ArrayLike,
    peer_radius: float,
    outsiders_local: ArrayLike | None = None,
    outsider_radii: ArrayLike | None = None,
    obstacles: ObstacleArraysLike | None = None,
    position: ArrayLike = (0.0, 0.0, 0.0),
    heading: float = 0.0,
    obstacle_range: float | None = None,
    resolution: tuple[int, int] = (181, 360),
    depth: NDArray[np.float64] | None = None,
) -> NDArray[np.uint8]:
    """The semantic image (h, w) uint8 of class codes; see the module docstring.

    peers_local (N, 3) and outsiders_local (M, 3): sphere centres in L (m), radii
    `peer_radius` and outsider_radii (M,) (m). obstacles in W; position (3,) the observer in
    W (m), heading ψ (rad). Without outsiders and obstacles this is exactly
    `render_observation(peers_local, peer_radius, resolution)` (as 0/1). depth: None, or a
    C-contiguous float64 (h, w) array that receives the hit distance (m along the ray) of
    every obstacle pixel; its other pixels keep what they held (reuse one buffer: readers
    look only where the image shows an obstacle, as the "near" law does).
    """
    h, w = check_resolution(resolution)
    depth_flat = _NO_RADII
    if depth is not None:
        if depth.shape != (h, w) or depth.dtype != np.float64 or not depth.flags.c_contiguous:
            raise ValueError(f"depth must be a C-contiguous float64 array of shape {(h, w)}")
        depth_flat = depth.reshape(-1)
    if not peer_radius >= 0.0:
        raise ValueError(f"peer_radius must be >= 0, got {peer_radius}")
    peers = as_centres(peers_local)
    outs = _rows(outsiders_local, 3, "outsiders_local")
    if obstacles is None:
        cyl, box, osph = _EMPTY[5], _EMPTY[6], _EMPTY[4]
    else:
        cyl = _rows(obstacles.cylinders, 5, "cylinders")
        box = _rows(obstacles.boxes, 6, "boxes")
        osph = _rows(obstacles.spheres, 4, "spheres")
    if outs.shape[0] == 0 and cyl.shape[0] + box.shape[0] + osph.shape[0] == 0:
        return render_observation(peers, peer_radius, (h, w)).view(np.uint8)  # today's path
    radii = _NO_RADII if outsider_radii is None else np.asarray(outsider_radii, dtype=np.float64)
    if radii.shape != (outs.shape[0],) or (radii.shape[0] and not (radii >= 0.0).all()):
        raise ValueError("outsider_radii must be one radius >= 0 per outsider")
    p = np.asarray(position, dtype=np.float64)
    cut = math.inf if obstacle_range is None else float(obstacle_range)
    if p.shape != (3,) or not math.isfinite(heading) or not cut >= 0.0:
        raise ValueError("position must be 3 numbers, heading finite, obstacle_range >= 0")
    rows, cols = semantic_tables(h, w)
    owner = _OWNER.get(h * w)
    if owner is None:
        owner = _OWNER.setdefault(h * w, np.empty(h * w, dtype=np.int32))
    img = np.zeros(h * w, dtype=np.uint8)
    if not kernels_semantic_draw.draw(
        peers,
        float(peer_radius),
        outs,
        radii,
        osph,
        cyl,
        box,
        p,
        float(heading),
        cut,
        rows,
        cols,
        img,
        owner,
        depth_flat,
    ):
        raise ValueError("obstacles, outsiders and position must be finite")
    return img.reshape(h, w)


def outsiders_in_view(
    offsets_local: ArrayLike,
    radii: ArrayLike,
    response: ClassResponse,
    rng: np.random.Generator | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(centres (M, 3) in L, radii (M,)) of the outsiders to draw: the peers' filters
    (`observation.neighbours_in_view`: noise, centre-distance range, blind spots) with the
    outsider class's `noise_std`, `range` and `blind_spots`."""
    centres = add_position_noise(offsets_local, response.noise_std, rng)
    r = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    if r.shape[0] != centres.shape[0]:
        raise ValueError("one radius per outsider")
    try:
        blind = kernels.BLIND_SPOT_CODES[response.blind_spots]
    except KeyError:
        raise ValueError(f"unknown blind_spots {response.blind_spots!r}") from None
    max_range = np.inf if response.range is None else float(response.range)
    keep = np.empty(centres.shape[0], dtype=np.bool_)
    kernels.view_mask(centres, max_range, blind, VERTICAL_LIMIT, _UVDAR_GAPS_ARRAY, keep)
    return np.ascontiguousarray(centres[keep]), np.ascontiguousarray(r[keep])



_LITS: dict[int, NDArray[np.int32]] = {}


def semantic_acceleration(
    image: ArrayLike,
    controller_s_rep: float,
    controller_s_att: float,
    response: str,
    obstacle: ClassResponse | None,
    outsider: ClassResponse | None,
    depth: NDArray[np.float64] | None = None,
    velocity: tuple[float, float] = (0.0, 0.0),
) -> NDArray[np.float64]:
    """The visual acceleration (3,) in L (m/s²) of a semantic image (h, w) of class codes.

    Peers (code 1): the peers' law with the controller's s_rep, s_att and response set,
    equal bit for bit to `visual_acceleration(image == 1, ...)`. Obstacles (2) and outsiders
    (3): each by its ClassResponse's law ("area": the peers' law with the class's gains and
    the controller's response set; "width": `kernels_semantic.width_law` in the rows
    |θ| <= band; "near": `kernels_semantic.near_law` in those rows, from `depth`, the
    (h, w) hit distances `render_semantic` wrote for this image: required when the image
    shows an obstacle, and `velocity`, the observer's horizontal (vx, vy) in L, m/s, for
    its lookahead), summed; a
    class whose response is None, or without pixels, adds nothing.
    """
    img = np.asarray(image)
    if img.ndim != 2:
        raise ValueError(f"image must be 2-D, got shape {img.shape}")
    h, w = check_resolution((img.shape[0], img.shape[1]))
    flat = np.ascontiguousarray(img, dtype=np.uint8).reshape(-1)
    words = flat[: 8 * (flat.shape[0] // 8)].view(np.uint64)
    if not words.flags.aligned:  # an offset view: copy to align the words (a flag: ~0.1 µs)
        flat = flat.copy()
        words = flat[: 8 * (flat.shape[0] // 8)].view(np.uint64)
    lits = _LITS.get(h * w)
    if lits is None:
        lits = _LITS.setdefault(h * w, np.empty((3, h * w), dtype=np.int32))
    laws = law_table(obstacle, outsider, h)
    depth_flat = _NO_RADII
    if laws[0, 0] == 3.0 and depth is not None:
        if depth.shape != img.shape or depth.dtype != np.float64:
            raise ValueError("law 'near' needs the image's depth: float64, the image's shape")
        depth_flat = np.ascontiguousarray(depth).reshape(-1)
    a = respond(
        flat,
        words,
        lits,
        *kernels.pixel_tables(h, w),
        response_code(response),
        float(controller_s_rep),
        float(controller_s_att),
        laws,
        half_columns(w),
        depth_flat,
        float(velocity[0]),
        float(velocity[1]),
    )
    if depth is None and math.isnan(a[0]) and laws[0, 0] == 3.0:
        raise ValueError("law 'near' needs the image's depth: float64, the image's shape")
    return np.array(a, dtype=np.float64)
