"""Drawing one semantic image: the scene's primitives, in order, into the flat image.

`draw` checks the inputs are finite, builds the geo table (`kernels_semantic.build_geo`:
every primitive relative to the observer, with its class and distance bounds) and the
column table of the observer's heading ψ (each column's azimuth in L and in W), draws the
peers with today's renderer (`kernels_render.render_neighbours`), then the outsiders and
the obstacles with `kernels_semantic_paint` (each pixel keeping the nearest surface). No
fastmath (bit-identity with visswarm_fly/core/reference_semantic.py).

Numba's on-disk cache recompiles a function when ITS file changes, not when a function it
calls from another file does: after editing kernels_render.py, kernels_semantic.py or
kernels_semantic_paint.py, touch this file too (or clear the caches).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.core.kernels_render import render_neighbours
from visswarm_fly.core.kernels_semantic import _FAR, _INF, _NEAR, build_geo
from visswarm_fly.core.kernels_semantic_paint import paint_prism, paint_sphere
from visswarm_fly.jit.compiler import njit


@njit(cache=True)
def _all_finite(a: NDArray[np.float64]) -> bool:
    for v in a.ravel():  # noqa: SIM110 (numba compiles loops, not generators)
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def draw(
    peers: NDArray[np.float64], peer_radius: float, outs: NDArray[np.float64],
    radii: NDArray[np.float64], osph: NDArray[np.float64], cyl: NDArray[np.float64],
    box: NDArray[np.float64], p: NDArray[np.float64], psi: float, cut: float,
    rows: NDArray[np.float64], cols_l: NDArray[np.float64], img: NDArray[np.uint8],
    owner: NDArray[np.int32], depth: NDArray[np.float64],
) -> bool:
    """Draw the scene into the all-zero flat image img (class codes); False (nothing drawn)
    when an outsider, obstacle or p is not finite.

    Peers (centres in L) first, by `kernels_render.render_neighbours` (today's renderer,
    so they are today's pixels), then outsiders, then obstacles, each obstacle cut at
    distance `cut` (m, inf = none) per pixel and skipped whole when entirely beyond it.
    rows (3, h), cols_l (2, w): `semantic.semantic_tables`; owner: scratch of length h·w
    (also the peers' lit list); depth: empty, or length h·w to receive the hit distance (m)
    of every obstacle pixel (other pixels untouched).
    """
    if not (
        _all_finite(outs)
        and _all_finite(osph)
        and _all_finite(cyl)
        and _all_finite(box)
        and _all_finite(p)
    ):
        return False
    geo = build_geo(peers, peer_radius, outs, radii, osph, cyl, box, p, psi)
    w = cols_l.shape[1]
    cols = np.empty((4, w))
    cpsi = math.cos(psi)
    spsi = math.sin(psi)
    for c in range(w):
        cols[0, c] = cols_l[0, c]
        cols[1, c] = cols_l[1, c]
        cols[2, c] = cpsi * cols_l[0, c] - spsi * cols_l[1, c]
        cols[3, c] = spsi * cols_l[0, c] + cpsi * cols_l[1, c]
    n_peers = peers.shape[0]
    render_neighbours(
        img, owner, 0, peers, 0, n_peers, peer_radius, rows[1], rows[0], cols_l[0], cols_l[1]
    )
    span_c = np.empty(w, dtype=np.int64)
    span_a = np.empty(w)
    span_b = np.empty(w)
    n_spheres_l = n_peers + outs.shape[0]
    for j in range(n_peers, geo.shape[0]):
        g = geo[j]
        if j < n_spheres_l:
            paint_sphere(img, owner, geo, j, _INF, n_peers, rows, cols, depth)
            continue
        near, far = g[_NEAR], g[_FAR]
        slack = 1e-9 * (1.0 + cut)
        if near > cut + slack:
            continue
        this_cut = cut if far >= cut - slack else _INF
        if g[0] == 1.0:
            paint_sphere(img, owner, geo, j, this_cut, n_peers, rows, cols, depth)
        else:
            paint_prism(
                img,
                owner,
                geo,
                j,
                this_cut,
                n_peers,
                psi,
                rows,
                cols,
                span_c,
                span_a,
                span_b,
                depth,
            )
    return True


__all__ = ["draw"]
