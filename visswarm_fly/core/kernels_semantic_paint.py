"""Painting the semantic image: the primitives of a geo table (kernels_semantic) into the
pixels they hit, each pixel keeping the nearest (its `owner`).

Spheres (peers, outsiders, obstacle spheres) are drawn row by row as
`kernels_render.render_neighbours` draws peers: per row one interval of columns from a
formula, kept when the exact rule (`kernels_render._is_lit`) confirms both its ends, else
walked pixel by pixel with that rule. Peers are drawn by `render_neighbours` itself, so
they are today's pixels. Prisms (cylinders, boxes): the footprint's columns once
(`kernels_semantic.prism_columns`), then per row two products decide "every footprint
column" or "none", and only rows crossing a cap's rim are tested per pixel.

A pixel claimed twice is settled by `_resolve`: the hit distance of the newcomer against
the owner's (against every peer's for a peer pixel, which has no owner), skipped when the
primitives' distance bounds (geo columns _NEAR, _FAR) already decide. Ties: the lower
class code. No fastmath (bit-identity with visswarm_fly/core/reference_semantic.py).

The scene (the geo table, the column table of the heading, the order of the primitives):
`kernels_semantic_draw.draw`, which calls these.

Numba's on-disk cache recompiles a function when ITS file changes, not when a function it
calls from another file does: after editing kernels_render.py or kernels_semantic.py,
touch this file and kernels_semantic_draw.py too (or clear the caches).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.core.kernels_render import (
    _FLAT_ROW,
    _ROW_MARGIN,
    _acos,
    _atan2,
    _is_lit,
)
from visswarm_fly.core.kernels_semantic import (
    _ELEV_MARGIN,
    _FAR,
    _INF,
    _NEAR,
    _SPAN_MARGIN,
    pixel_t,
    prism_columns,
    prism_row_t,
    sphere_t,
)
from visswarm_fly.jit.compiler import njit


@njit(cache=True, inline="always")
def _resolve(
    img: NDArray[np.uint8], owner: NDArray[np.int32], geo: NDArray[np.float64], k: int,
    r: int, c: int, j: int, cls: int, t: float, n_peers: int,
    rows: NDArray[np.float64], cols: NDArray[np.float64], depth: NDArray[np.float64],
) -> None:
    """Pixel k = (r, c), already drawn, is also hit by primitive j (class cls, distance t):
    keep the nearer of it and the owner (ties: the lower class); an obstacle that wins
    writes t into depth[k] (when depth is not empty)."""
    cur = img[k]
    if cur == 1:  # peers are drawn without owners: does some peer hit at <= t?
        ct = rows[0, r]
        st = rows[1, r]
        cc = cols[0, c]
        sc = cols[1, c]
        for i in range(n_peers):
            if t < geo[i, _NEAR]:
                continue
            if sphere_t(ct, st, cc, sc, geo[i, 2], geo[i, 3], geo[i, 4], geo[i, 5], geo[i, 6]) <= t:
                return
        img[k] = cls
        owner[k] = j
        if cls == 2 and depth.shape[0]:
            depth[k] = t
        return
    o = owner[k]
    if t < geo[o, _NEAR]:
        wins = True
    elif t > geo[o, _FAR]:
        wins = False
    else:
        t_old = pixel_t(geo, o, r, c, rows, cols)
        wins = t < t_old or (t == t_old and cls < cur)
    if wins:
        img[k] = cls
        owner[k] = j
        if cls == 2 and depth.shape[0]:
            depth[k] = t


@njit(cache=True)
def _claim_run(
    img: NDArray[np.uint8], owner: NDArray[np.int32], geo: NDArray[np.float64], j: int,
    r: int, first: int, count: int, cut: float, n_peers: int,
    rows: NDArray[np.float64], cols: NDArray[np.float64], depth: NDArray[np.float64],
) -> None:
    """Claim `count` columns of row r from column `first` (any integer, wrapping) for sphere
    j; cut < inf: only pixels with t <= cut; obstacle pixels' t into depth (if not empty)."""
    w = cols.shape[1]
    cls = int(geo[j, 1])
    ci = 0 if geo[j, 0] == 0.0 else 2
    cx = geo[j, 2]
    cy = geo[j, 3]
    cz = geo[j, 4]
    c2 = geo[j, 5]
    r2 = geo[j, 6]
    ct = rows[0, r]
    st = rows[1, r]
    base = r * w
    c = first
    while c < 0:
        c += w
    while c >= w:
        c -= w
    use_cut = cut < _INF or (cls == 2 and depth.shape[0] > 0)
    for _ in range(count):
        k = base + c
        t = np.nan
        if use_cut:
            t = sphere_t(ct, st, cols[ci, c], cols[ci + 1, c], cx, cy, cz, c2, r2)
        if not use_cut or t <= cut:
            if img[k] == 0:
                img[k] = cls
                owner[k] = j
                if cls == 2 and depth.shape[0]:
                    depth[k] = t
            else:
                if t != t:
                    t = sphere_t(ct, st, cols[ci, c], cols[ci + 1, c], cx, cy, cz, c2, r2)
                _resolve(img, owner, geo, k, r, c, j, cls, t, n_peers, rows, cols, depth)
        c += 1
        if c == w:
            c = 0


@njit(cache=True)
def paint_sphere(
    img: NDArray[np.uint8], owner: NDArray[np.int32], geo: NDArray[np.float64], j: int,
    cut: float, n_peers: int, rows: NDArray[np.float64], cols: NDArray[np.float64],
    depth: NDArray[np.float64],
) -> None:
    """Draw sphere j row by row (kernels_render.render_neighbours' intervals, each checked by
    the exact rule at both ends), claiming its pixels; cut < inf: only where t <= cut."""
    h = rows.shape[1]
    w = cols.shape[1]
    g = geo[j]
    ci = 0 if g[0] == 0.0 else 2
    cos_p = cols[ci]
    sin_p = cols[ci + 1]
    cx = g[2]
    cy = g[3]
    cz = g[4]
    c2 = g[5]
    r2 = g[6]
    if not (c2 < np.inf):
        return
    radius = math.sqrt(r2)
    rows_per_rad = (h - 1) / math.pi
    cols_per_rad = w / (2.0 * math.pi)
    inside = c2 <= r2
    rho2 = g[7] * g[7] + g[8] * g[8]
    rho = math.sqrt(rho2)
    flat = rho2 <= (_FLAT_ROW * _FLAT_ROW) * c2
    if inside:
        threshold = 0.0
        row_lo = 0
        row_hi = h - 1
    else:
        threshold = math.sqrt(c2 - r2)
        theta_c = _atan2(cz, rho)
        reach = min(radius / threshold + _ROW_MARGIN, math.pi)
        row_lo = max(math.ceil((math.pi / 2 - theta_c - reach) * rows_per_rad), 0)
        row_hi = min(math.floor((math.pi / 2 - theta_c + reach) * rows_per_rad), h - 1)
    x_c = _atan2(g[8], g[7]) * cols_per_rad
    peak = round(x_c)
    peak_side = peak + 1 if x_c > peak else peak - 1
    for r in range(row_lo, row_hi + 1):
        ct = rows[0, r]
        st = rows[1, r]
        if flat or ct <= _FLAT_ROW:
            for c in range(w):
                if _is_lit(c, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p):
                    _claim_run(img, owner, geo, j, r, c, 1, cut, n_peers, rows, cols, depth)
            continue
        u = (threshold - st * cz) / (ct * rho)
        if -1.0 < u < 1.0:
            half = _acos(u) * cols_per_rad
            lo = math.ceil(x_c - half)
            hi = math.floor(x_c + half)
            if lo <= hi and hi - lo + 1 < w:
                first_lit = _is_lit(lo, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p)
                last_lit = _is_lit(hi, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p)
                before = _is_lit(lo - 1, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p)
                after = _is_lit(hi + 1, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p)
                if (first_lit & last_lit) > (before | after):
                    _claim_run(
                        img, owner, geo, j, r, lo, hi - lo + 1, cut, n_peers, rows, cols, depth
                    )
                    continue
        if _is_lit(peak, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p):
            seed = peak
        elif _is_lit(peak_side, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p):
            seed = peak_side
        else:
            continue
        lo = seed
        while seed - lo < w - 1 and _is_lit(
            lo - 1, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p
        ):
            lo -= 1
        hi = seed
        while hi - lo < w - 1 and _is_lit(hi + 1, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p):
            hi += 1
        _claim_run(img, owner, geo, j, r, lo, hi - lo + 1, cut, n_peers, rows, cols, depth)


@njit(cache=True)
def _prism_span(g: NDArray[np.float64], psi: float, w: int) -> tuple[int, int]:
    """(first column, count) of the columns a prism's footprint can cover (all when the
    observer stands over or next to it); margins far above the rule's rounding."""
    cols_per_rad = w / (2.0 * math.pi)
    if g[0] == 2.0:
        ox = g[2]
        oy = g[3]
        radius = g[5]
        rho = math.sqrt(ox * ox + oy * oy)
        if rho <= radius * (1.0 + 1e-9) + 1e-9:
            return 0, w
        centre = math.atan2(-oy, -ox)
        half = math.asin(radius / rho)
        low = centre - half
        high = centre + half
    else:
        eps = 1e-9
        if g[2] <= eps and g[3] >= -eps and g[4] <= eps and g[5] >= -eps:
            return 0, w
        centre = math.atan2(0.5 * (g[4] + g[5]), 0.5 * (g[2] + g[3]))
        low = 0.0
        high = 0.0
        for x in (g[2], g[3]):
            for y in (g[4], g[5]):
                d = math.atan2(y, x) - centre
                if d > math.pi:
                    d -= 2.0 * math.pi
                elif d < -math.pi:
                    d += 2.0 * math.pi
                low = min(low, d)
                high = max(high, d)
        low += centre
        high += centre
    first = math.floor((low - psi) * cols_per_rad) - _SPAN_MARGIN
    last = math.ceil((high - psi) * cols_per_rad) + _SPAN_MARGIN
    return first, min(last - first + 1, w)


@njit(cache=True)
def paint_prism(
    img: NDArray[np.uint8], owner: NDArray[np.int32], geo: NDArray[np.float64], j: int,
    cut: float, n_peers: int, psi: float, rows: NDArray[np.float64], cols: NDArray[np.float64],
    span_c: NDArray[np.int64], span_a: NDArray[np.float64], span_b: NDArray[np.float64],
    depth: NDArray[np.float64],
) -> None:
    """Draw the cylinder or box j: its footprint's columns once, then each row by two
    products (whole footprint or nothing) or, where a cap's rim crosses the row, per pixel;
    cut < inf: only where t <= cut. span_*: scratch of length w."""
    h = rows.shape[1]
    w = cols.shape[1]
    g = geo[j]
    zb = g[8]
    zt = g[9]
    first, count = _prism_span(g, psi, w)
    n = 0
    a_min = _INF
    a_max = -_INF
    b_min = _INF
    b_max = -_INF
    c = first
    while c < 0:
        c += w
    while c >= w:
        c -= w
    for _ in range(count):
        sa, sb = prism_columns(cols[2, c], cols[3, c], g[0], g[2], g[3], g[4], g[5])
        if sa <= sb:
            span_c[n] = c
            span_a[n] = sa
            span_b[n] = sb
            n += 1
            a_min = min(a_min, sa)
            a_max = max(a_max, sa)
            b_min = min(b_min, sb)
            b_max = max(b_max, sb)
        c += 1
        if c == w:
            c = 0
    if n == 0:
        return
    # Elevation range: the top edge nearest (or, below the observer, farthest), the bottom
    # edge likewise; straight up/down when the observer stands over the footprint.
    if zt >= 0.0:
        top = 0.5 * math.pi if a_min <= 0.0 else math.atan2(zt, a_min)
    else:
        top = math.atan2(zt, b_max)
    if zb <= 0.0:
        bottom = -0.5 * math.pi if a_min <= 0.0 else math.atan2(zb, a_min)
    else:
        bottom = math.atan2(zb, b_max)
    rows_per_rad = (h - 1) / math.pi
    use_cut = cut < _INF or depth.shape[0] > 0
    row_lo = max(math.ceil((math.pi / 2 - top - _ELEV_MARGIN) * rows_per_rad), 0)
    row_hi = min(math.floor((math.pi / 2 - bottom + _ELEV_MARGIN) * rows_per_rad), h - 1)
    for r in range(row_lo, row_hi + 1):
        tau = rows[2, r]
        ct = rows[0, r]
        up = tau >= 0.0
        if up:
            every = a_max * tau <= zt and b_min * tau >= zb
            some = a_min * tau <= zt and b_max * tau >= zb
        else:
            every = b_min * tau <= zt and a_max * tau >= zb
            some = b_max * tau <= zt and a_min * tau >= zb
        if not some:
            continue
        base = r * w
        for i in range(n):
            sa = span_a[i]
            sb = span_b[i]
            if not every:
                if up:
                    if not (sa * tau <= zt and sb * tau >= zb):
                        continue
                elif not (sb * tau <= zt and sa * tau >= zb):
                    continue
            t = prism_row_t(sa, sb, tau, ct, zb, zt) if use_cut else np.nan
            if t > cut:
                continue
            c = span_c[i]
            k = base + c
            if img[k] == 0:
                img[k] = 2
                owner[k] = j
                if depth.shape[0]:
                    depth[k] = t
            else:
                if t != t:
                    t = prism_row_t(sa, sb, tau, ct, zb, zt)
                _resolve(img, owner, geo, k, r, c, j, 2, t, n_peers, rows, cols, depth)


__all__ = ["paint_prism", "paint_sphere"]
