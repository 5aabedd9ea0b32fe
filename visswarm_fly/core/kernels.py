"""Numba kernels of the observation (docs/model.md, 2) and the visual controller (3).

The direct method tests every pixel against every neighbour (h·w·N tests). Here each
neighbour is drawn row by row (`kernels_render.render_neighbours`): the pixels a sphere
lights in one image row are one azimuth interval, which a formula gives and the exact
per-pixel rule of docs/model.md checks at both ends, so the image is bit-identical to the
reference with about four pixel tests per row of the silhouette.

Every newly lit pixel is appended to a `lit` list; the controller sums area and edges over
that list only (each lit pixel once, because a pixel is appended only when it turns on)
and then clears exactly those pixels, so a scratch image is all-zero again after each agent.

No fastmath anywhere: reassociation or fused multiply-add in the pixel rule would flip
pixels on the silhouette boundary and break bit-identity with the reference.

Numba's on-disk cache (cache=True) recompiles a function when ITS file changes, not when a
function it calls from another file does: after editing kernels_render.py, also touch the
callers' files (this one, swarm_controller.py) or clear the caches.

Images here are flat uint8 arrays of length h·w, index k = r·w + c.
Tables (per resolution, cached in `pixel_tables`): sin θ(r), cos θ(r), cos φ(c), sin φ(c)
with θ(r) = π/2 - π r/(h-1), φ(c) = 2π c/w, computed by numpy exactly as the reference does.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.core.kernels_render import render_neighbours
from visswarm_fly.jit.compiler import njit, prange

RESPONSE_CODES = {"spherical": 0, "planar": 1}

@lru_cache(maxsize=16)
def pixel_tables(
    h: int, w: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(sin θ, cos θ) per row and (cos φ, sin φ) per column of an h×w image; computed once.

    The caller must not modify them (they are shared by every call at this resolution).
    """
    theta = np.pi / 2 - np.pi * np.arange(h, dtype=np.float64) / (h - 1)
    phi = 2 * np.pi * np.arange(w, dtype=np.float64) / w
    return np.sin(theta), np.cos(theta), np.cos(phi), np.sin(phi)


@njit(cache=True)
def react_lit(
    img: NDArray[np.uint8],
    lit: NDArray[np.int32],
    n_lit: int,
    sin_t: NDArray[np.float64],
    cos_t: NDArray[np.float64],
    cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64],
    s_rep: float,
    s_att: float,
    response: int,
) -> tuple[float, float, float]:
    """a_vis in L (m/s²) from the lit pixels lit[:n_lit] of img (each listed once).

    a = -S_rep Δα² A + S_att Δα E with A the area sum and E the edge sum of the response
    vectors times cos θ; spherical: both of (cos θ cos φ, cos θ sin φ, sin θ);
    planar: A of (cos φ, sin φ, 0), E of (cos φ, sin φ, sin θ).
    """
    h = sin_t.shape[0]
    w = cos_p.shape[0]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    inv_w = 1.0 / w
    for i in range(n_lit):
        k = lit[i]
        # r = k // w without an integer division (slow, and in the hot loop): the float
        # quotient is off by at most one, which the two comparisons repair.
        r = int(k * inv_w)
        if r * w > k:
            r -= 1
        elif (r + 1) * w <= k:
            r += 1
        c = k - r * w
        row = k - c
        # Edge: some 4-neighbour dark. Branch-free (selects, not `or`): whether a pixel is an
        # edge is close to a coin flip for small silhouettes, which defeats branch prediction.
        up = img[k - w] if r > 0 else 1
        down = img[k + w] if r < h - 1 else 1
        left = img[row + c - 1] if c > 0 else img[row + w - 1]
        right = img[row + c + 1] if c < w - 1 else img[row]
        edge = 1.0 - float(up & down & left & right)
        ct = cos_t[r]
        if response == 0:  # spherical: r_rep = -r_att = -(cos θ cos φ, cos θ sin φ, sin θ)
            vx = ct * cos_p[c] * ct
            vy = ct * sin_p[c] * ct
            vz = sin_t[r] * ct
            a2 += vz
        else:  # planar: r_rep = -(cos φ, sin φ, 0), r_att = (cos φ, sin φ, sin θ)
            vx = cos_p[c] * ct
            vy = sin_p[c] * ct
            vz = sin_t[r] * ct
        a0 += vx
        a1 += vy
        e0 += edge * vx
        e1 += edge * vy
        e2 += edge * vz
    d_alpha = 2.0 * math.pi / w
    k_rep = -s_rep * d_alpha * d_alpha
    k_att = s_att * d_alpha
    return (k_rep * a0 + k_att * e0, k_rep * a1 + k_att * e1, k_rep * a2 + k_att * e2)


@njit(cache=True)
def clear_lit(img: NDArray[np.uint8], lit: NDArray[np.int32], n_lit: int) -> None:
    """Reset exactly the pixels lit[:n_lit] so the scratch image is all-zero again."""
    for i in range(n_lit):
        img[lit[i]] = 0


@njit(cache=True)
def render_image(
    centres: NDArray[np.float64],
    radius: float,
    sin_t: NDArray[np.float64],
    cos_t: NDArray[np.float64],
    cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64],
    img: NDArray[np.uint8],
) -> None:
    """Draw the neighbour centres (N, 3) in L into the all-zero flat image img (0/1 per pixel).

    The caller allocates every array a kernel hands back: boxing a new array for Python
    costs an unpickle per call, more than drawing a far neighbour.
    """
    lit = np.empty(img.shape[0], dtype=np.int32)
    render_neighbours(img, lit, 0, centres, 0, centres.shape[0], radius, sin_t, cos_t, cos_p, sin_p)


@njit(cache=True)
def react_image(
    img: NDArray[np.uint8],
    words: NDArray[np.uint64],
    sin_t: NDArray[np.float64],
    cos_t: NDArray[np.float64],
    cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64],
    s_rep: float,
    s_att: float,
    response: int,
) -> tuple[float, float, float]:
    """a_vis in L (m/s²) of a whole flat 0/1 image (any source): lists its lit pixels, then
    reacts. `words` is the image's first 8·(len // 8) bytes viewed as uint64, so the scan
    skips eight dark pixels at a time (most of a typical image is dark)."""
    lit = np.empty(img.shape[0], dtype=np.int32)
    n_lit = 0
    for i in range(words.shape[0]):
        if words[i] != 0:
            for k in range(8 * i, 8 * i + 8):
                if img[k] != 0:
                    lit[n_lit] = k
                    n_lit += 1
    for k in range(8 * words.shape[0], img.shape[0]):
        if img[k] != 0:
            lit[n_lit] = k
            n_lit += 1
    return react_lit(img, lit, n_lit, sin_t, cos_t, cos_p, sin_p, s_rep, s_att, response)


@njit(cache=True)
def observe_and_react(
    offsets: NDArray[np.float64],
    start: int,
    stop: int,
    radius: float,
    sin_t: NDArray[np.float64],
    cos_t: NDArray[np.float64],
    cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64],
    s_rep: float,
    s_att: float,
    response: int,
    img: NDArray[np.uint8],
    lit: NDArray[np.int32],
) -> tuple[float, float, float]:
    """One agent's fused render + react over offsets[start:stop] in its L; img must be all-zero
    on entry and is all-zero again on return."""
    n_lit = render_neighbours(img, lit, 0, offsets, start, stop, radius, sin_t, cos_t, cos_p, sin_p)
    a = react_lit(img, lit, n_lit, sin_t, cos_t, cos_p, sin_p, s_rep, s_att, response)
    clear_lit(img, lit, n_lit)
    return a


@njit(cache=True)
def accelerations_serial(
    offsets: NDArray[np.float64],
    starts: NDArray[np.int64],
    radius: float,
    sin_t: NDArray[np.float64],
    cos_t: NDArray[np.float64],
    cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64],
    s_rep: float,
    s_att: float,
    response: int,
    images: NDArray[np.uint8],
    lits: NDArray[np.int32],
    out: NDArray[np.float64],
) -> None:
    """Into out (N, 3): a_vis of N agents one after the other, on scratch images[0]."""
    n = starts.shape[0] - 1
    for i in range(n):
        a = observe_and_react(
            offsets, starts[i], starts[i + 1], radius, sin_t, cos_t, cos_p, sin_p,
            s_rep, s_att, response, images[0], lits[0],
        )
        out[i, 0] = a[0]
        out[i, 1] = a[1]
        out[i, 2] = a[2]


@njit(cache=True, parallel=True)
def accelerations_parallel(
    offsets: NDArray[np.float64],
    starts: NDArray[np.int64],
    radius: float,
    sin_t: NDArray[np.float64],
    cos_t: NDArray[np.float64],
    cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64],
    s_rep: float,
    s_att: float,
    response: int,
    images: NDArray[np.uint8],
    lits: NDArray[np.int32],
    out: NDArray[np.float64],
) -> None:
    """Into out (N, 3): a_vis of N agents: the agents are cut into one contiguous block per scratch
    image and the blocks run in parallel (each block owns its image, so no sharing)."""
    n = starts.shape[0] - 1
    n_blocks = images.shape[0]
    for b in prange(n_blocks):
        img = images[b]
        lit = lits[b]
        for i in range(b * n // n_blocks, (b + 1) * n // n_blocks):
            a = observe_and_react(
                offsets, starts[i], starts[i + 1], radius, sin_t, cos_t, cos_p, sin_p,
                s_rep, s_att, response, img, lit,
            )
            out[i, 0] = a[0]
            out[i, 1] = a[1]
            out[i, 2] = a[2]


class ScratchImages:
    """Per-resolution scratch images (all-zero between calls) and lit lists, one per block.

    Numba kernels run with the GIL held (no nogil), so two Python threads never share them.
    """

    def __init__(self) -> None:
        self._store: dict[tuple[int, int, int], tuple[NDArray[np.uint8], NDArray[np.int32]]] = {}

    def is_clear(self) -> bool:
        """True when every scratch image is all-zero (the invariant between calls)."""
        return not any(images.any() for images, _ in self._store.values())

    def get(self, h: int, w: int, blocks: int) -> tuple[NDArray[np.uint8], NDArray[np.int32]]:
        key = (h, w, blocks)
        if key not in self._store:
            self._store[key] = (
                np.zeros((blocks, h * w), dtype=np.uint8),
                np.zeros((blocks, h * w), dtype=np.int32),
            )
        return self._store[key]


SCRATCH = ScratchImages()


BLIND_SPOT_CODES = {"none": 0, "vertical": 1, "uvdar": 2}


@njit(cache=True)
def is_visible(
    x: float,
    y: float,
    z: float,
    max_range: float,
    blind_spots: int,
    vertical_limit: float,
    gaps: NDArray[np.float64],
) -> bool:
    """True when an agent can see a neighbour centred at (x, y, z) in its L (docs/model.md, 2).

    Finite, centre distance <= max_range (inf: unlimited), and for blind_spots 1 (`vertical`)
    or 2 (`uvdar`) elevation |θ| <= vertical_limit; for 2 also φ ∈ [0, 2π) outside every
    closed interval gaps[i] = (low, high). The one definition of the view filter: `view_mask`
    and the fused control step (`swarm_controller.see_and_react`) both call it.
    """
    ok = math.isfinite(x) and math.isfinite(y) and math.isfinite(z)
    if ok and max_range < np.inf:
        ok = x * x + y * y + z * z <= max_range * max_range
    if ok and blind_spots > 0:
        ok = abs(math.atan2(z, math.hypot(x, y))) <= vertical_limit
        if ok and blind_spots == 2:
            phi = math.atan2(y, x)
            if phi < 0.0:
                phi += 2.0 * math.pi
            for g in range(gaps.shape[0]):
                if gaps[g, 0] <= phi <= gaps[g, 1]:
                    ok = False
    return ok


@njit(cache=True)
def view_mask(
    centres: NDArray[np.float64],
    max_range: float,
    blind_spots: int,
    vertical_limit: float,
    gaps: NDArray[np.float64],
    keep: NDArray[np.bool_],
) -> None:
    """Into keep (N,): `is_visible` of every centre (N, 3) in L. One compiled loop: at N = 1
    agent the numpy version's dozen small array calls cost more than the drawing."""
    for i in range(centres.shape[0]):
        keep[i] = is_visible(
            centres[i, 0], centres[i, 1], centres[i, 2],
            max_range, blind_spots, vertical_limit, gaps,
        )


@njit(cache=True)
def starts_are_valid(starts: NDArray[np.int64], n_rows: int) -> bool:
    """CSR row offsets: starts[0] == 0, never decreasing, starts[-1] == n_rows."""
    if starts.shape[0] == 0:
        return False
    if starts[0] != 0 or starts[starts.shape[0] - 1] != n_rows:
        return False
    for i in range(starts.shape[0] - 1):  # noqa: SIM110 (numba compiles loops, not generators)
        if starts[i + 1] < starts[i]:
            return False
    return True
