"""Numba kernels of the semantic image: peers, obstacles and outsiders, nearest surface wins.

Every primitive is one row of a `geo` table (float64, built by `build_geo`):

    kind 0  sphere in L (peer, outsider) [0, class, cx, cy, cz, |c|², R², cx, cy, -]
    kind 1  obstacle sphere (W)          [1, 2, cx-px, cy-py, cz-pz, |c|², R², lx, ly, -]
    kind 2  vertical cylinder (W)        [2, 2, px-cx, py-cy, ox²+oy²-R², R, -, -, zb, zt]
    kind 3  axis-aligned box (W)         [3, 2, x0, x1, y0, y1, -, -, zb, zt]

with x0 = min_x - px, ..., zb = bottom - pz, zt = top - pz, and (lx, ly) the sphere centre
rotated into L (only to place it in the image; the pixel rule uses the W values); columns
10 and 11 bound every hit distance on the primitive (near, far, m, with slack).

Pixel rays: d_L = (cos θ cos φ, cos θ sin φ, sin θ); in W, d_W = (cos θ cW, cos θ sW, sin θ)
with the rotated column tables cW = cψ cos φ - sψ sin φ, sW = sψ cos φ + cψ sin φ.

Spheres: the peers' rule (kernels_render) with its hit distance t = d·c - sqrt(R² - m),
m = |c|² - (d·c)² (0 inside). Vertical prisms (cylinders, boxes) are parametrised by the
HORIZONTAL distance s along the column's direction (cW, sW): each column has one interval
[sa, sb] (s >= 0) where its vertical half-plane crosses the prism's footprint (circle:
quadratic; rectangle: slabs), independent of the row; a row of slope τ = sin θ / cos θ
hits where the heights s·τ over [sa, sb] meet [zb, zt]. Multiplication by τ is monotone in
floating point, so "every column of the footprint passes this row" is two products of the
extreme sa, sb: a row is filled without a per-pixel test except where it crosses a cap's
rim. Hit distance along the ray: t = s_entry / cos θ.

These are the exact per-pixel rules (the reference, visswarm_fly/core/reference_semantic.py, uses
the same expressions term for term); kernels_semantic_paint draws with them, each pixel
keeping the nearest primitive (ties: the lower class code, peer 1 over obstacle 2 over
outsider 3). No fastmath. Images: flat uint8, index k = r·w + c.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.jit.compiler import njit

GEO_COLUMNS = 12
_NEAR = 10  # geo columns: bounds (m) of every hit distance on the primitive, with slack
_FAR = 11
_INF = np.inf
# Columns added on each side of a prism's footprint span, and the elevation margin (rad) of
# its row range: both far above the rounding of the per-pixel rule.
_SPAN_MARGIN = 2
_ELEV_MARGIN = 1e-7
# The near law's least hit distance (m): nearer pixels push as from this distance.
NEAR_MIN = 0.1


@njit(cache=True, inline="always")
def sphere_t(
    ct: float, st: float, cc: float, sc: float, cx: float, cy: float, cz: float, c2: float,
    r2: float,
) -> float:
    """Hit distance (m) of the pixel ray (ct·cc, ct·sc, st) on the sphere centred at (cx, cy,
    cz) relative to the observer (c2 = |c|², r2 = R²); inf: miss. Lit as `_is_lit`."""
    dot = (ct * cc) * cx + (ct * sc) * cy + st * cz
    if c2 <= r2:
        return 0.0 if dot >= 0.0 else _INF
    if dot > 0.0:
        m = c2 - dot * dot
        if m <= r2:
            return dot - math.sqrt(r2 - m)
    return _INF


@njit(cache=True, inline="always")
def prism_columns(
    cw: float, sw: float, kind: float, g2: float, g3: float, g4: float, g5: float
) -> tuple[float, float]:
    """(sa, sb): horizontal distances (m) where the column (cw, sw) crosses the footprint of
    the prism of `kind` with geo values g2..g5, sa >= 0; (inf, -inf) when it does not."""
    if kind == 2.0:  # circle of the cylinder
        a = cw * cw + sw * sw
        b = g2 * cw + g3 * sw
        disc = b * b - a * g4
        if disc < 0.0:
            return _INF, -_INF
        root = math.sqrt(disc)
        s1 = (-b + root) / a
        if s1 < 0.0:
            return _INF, -_INF
        return max((-b - root) / a, 0.0), s1
    if cw == 0.0:
        if g2 <= 0.0 <= g3:
            lo_x = -_INF
            hi_x = _INF
        else:
            return _INF, -_INF
    else:
        ta = g2 / cw
        tb = g3 / cw
        lo_x = min(ta, tb)
        hi_x = max(ta, tb)
    if sw == 0.0:
        if g4 <= 0.0 <= g5:
            lo_y = -_INF
            hi_y = _INF
        else:
            return _INF, -_INF
    else:
        ta = g4 / sw
        tb = g5 / sw
        lo_y = min(ta, tb)
        hi_y = max(ta, tb)
    s_in = max(lo_x, lo_y)
    s_out = min(hi_x, hi_y)
    if s_in > s_out or s_out < 0.0:
        return _INF, -_INF
    return max(s_in, 0.0), s_out


@njit(cache=True, inline="always")
def prism_row_t(sa: float, sb: float, tau: float, ct: float, zb: float, zt: float) -> float:
    """Hit distance (m) along the ray of slope tau (cos θ = ct) given its column's [sa, sb];
    inf when the heights s·tau over [sa, sb] miss [zb, zt]."""
    if sa > sb:
        return _INF
    za = sa * tau
    zc = sb * tau
    if min(za, zc) > zt or max(za, zc) < zb:
        return _INF
    if zb <= za <= zt:
        s = sa
    elif tau > 0.0:
        s = zb / tau
    else:
        s = zt / tau
    return s / ct


@njit(cache=True, inline="always")
def pixel_t(
    geo: NDArray[np.float64], j: int, r: int, c: int,
    rows: NDArray[np.float64], cols: NDArray[np.float64],
) -> float:
    """Hit distance (m) of pixel (r, c) on primitive j (no range cut); inf: miss.
    rows = (cos θ, sin θ, tan θ) per row, cols = (cos φ, sin φ, cW, sW) per column."""
    kind = geo[j, 0]
    ct = rows[0, r]
    if kind <= 1.0:
        ci = 0 if kind == 0.0 else 2
        return sphere_t(
            ct,
            rows[1, r],
            cols[ci, c],
            cols[ci + 1, c],
            geo[j, 2],
            geo[j, 3],
            geo[j, 4],
            geo[j, 5],
            geo[j, 6],
        )
    sa, sb = prism_columns(cols[2, c], cols[3, c], kind, geo[j, 2], geo[j, 3], geo[j, 4], geo[j, 5])
    return prism_row_t(sa, sb, rows[2, r], ct, geo[j, 8], geo[j, 9])


@njit(cache=True)
def _sphere_row(
    g: NDArray[np.float64], kind: float, cls: float, cx: float, cy: float, cz: float,
    rad: float, lx: float, ly: float,
) -> None:
    g[0] = kind
    g[1] = cls
    g[2] = cx
    g[3] = cy
    g[4] = cz
    g[5] = cx * cx + cy * cy + cz * cz
    g[6] = rad * rad
    g[7] = lx
    g[8] = ly


@njit(cache=True)
def build_geo(
    peers: NDArray[np.float64], peer_radius: float, outs: NDArray[np.float64],
    radii: NDArray[np.float64], osph: NDArray[np.float64], cyl: NDArray[np.float64],
    box: NDArray[np.float64], p: NDArray[np.float64], psi: float,
) -> NDArray[np.float64]:
    """The geo table (module docstring): peers, outsiders, obstacle spheres, cylinders,
    boxes, in that order, relative to the observer at p (W, m) with heading psi."""
    n = peers.shape[0] + outs.shape[0] + osph.shape[0] + cyl.shape[0] + box.shape[0]
    geo = np.zeros((n, GEO_COLUMNS))
    cpsi = math.cos(psi)
    spsi = math.sin(psi)
    px = p[0]
    py = p[1]
    pz = p[2]
    j = 0
    for i in range(peers.shape[0]):
        cx = peers[i, 0]
        cy = peers[i, 1]
        _sphere_row(geo[j], 0.0, 1.0, cx, cy, peers[i, 2], peer_radius, cx, cy)
        j += 1
    for i in range(outs.shape[0]):
        cx = outs[i, 0]
        cy = outs[i, 1]
        _sphere_row(geo[j], 0.0, 3.0, cx, cy, outs[i, 2], radii[i], cx, cy)
        j += 1
    for i in range(osph.shape[0]):
        cx = osph[i, 0] - px
        cy = osph[i, 1] - py
        lx = cpsi * cx + spsi * cy
        ly = cpsi * cy - spsi * cx
        _sphere_row(geo[j], 1.0, 2.0, cx, cy, osph[i, 2] - pz, osph[i, 3], lx, ly)
        j += 1
    for i in range(cyl.shape[0]):
        g = geo[j]
        ox = px - cyl[i, 0]
        oy = py - cyl[i, 1]
        rad = cyl[i, 2]
        g[0] = 2.0
        g[1] = 2.0
        g[2] = ox
        g[3] = oy
        g[4] = ox * ox + oy * oy - rad * rad
        g[5] = rad
        g[8] = cyl[i, 3] - pz
        g[9] = cyl[i, 4] - pz
        j += 1
    for i in range(box.shape[0]):
        g = geo[j]
        g[0] = 3.0
        g[1] = 2.0
        g[2] = box[i, 0] - px
        g[3] = box[i, 3] - px
        g[4] = box[i, 1] - py
        g[5] = box[i, 4] - py
        g[8] = box[i, 2] - pz
        g[9] = box[i, 5] - pz
        j += 1
    for j in range(n):
        near, far = obstacle_reach(geo[j])
        geo[j, _NEAR] = near * (1.0 - 1e-12) - 1e-12
        geo[j, _FAR] = far * (1.0 + 1e-12) + 1e-12
    return geo


@njit(cache=True)
def obstacle_reach(g: NDArray[np.float64]) -> tuple[float, float]:
    """(least, greatest) distance (m) from the observer to geo row g's sphere or the
    bounding box of its prism."""
    if g[0] <= 1.0:
        d = math.sqrt(g[5])
        radius = math.sqrt(g[6])
        return max(d - radius, 0.0), d + radius
    if g[0] == 2.0:
        radius = g[5]
        x0 = -g[2] - radius
        x1 = -g[2] + radius
        y0 = -g[3] - radius
        y1 = -g[3] + radius
    else:
        x0 = g[2]
        x1 = g[3]
        y0 = g[4]
        y1 = g[5]
    z0 = g[8]
    z1 = g[9]
    nx = max(x0, -x1, 0.0)
    ny = max(y0, -y1, 0.0)
    nz = max(z0, -z1, 0.0)
    fx = max(abs(x0), abs(x1))
    fy = max(abs(y0), abs(y1))
    fz = max(abs(z0), abs(z1))
    return math.sqrt(nx * nx + ny * ny + nz * nz), math.sqrt(fx * fx + fy * fy + fz * fz)


@njit(cache=True)
def run_push(
    start: int, n: int, s_rep: float, exponent: float, half: NDArray[np.float64]
) -> tuple[float, float]:
    """The push (x, y) of a run of n columns from column `start`: s_rep·(2πn/w)^exponent
    along -(cos, sin) of its centre, read from half = (cos, sin) per half column (2, 2w)."""
    w2 = half.shape[1]
    width = n * (2.0 * math.pi / (w2 // 2))
    push = s_rep * (width * width * width if exponent == 3.0 else width**exponent)
    m = 2 * start + n - 1  # the centre in half columns
    while m >= w2:
        m -= w2
    return -push * half[0, m], -push * half[1, m]


@njit(cache=True)
def width_law(
    lit: NDArray[np.int32], n_lit: int, row_lo: int, row_hi: int, s_rep: float,
    exponent: float, half: NDArray[np.float64],
) -> tuple[float, float]:
    """The width law's (x, y) in L (m/s²) from one class's lit pixels lit[:n_lit] (rising):
    in rows row_lo..row_hi each run of consecutive columns (one over the seam; a whole row
    pushes nothing) pushes as `run_push`; the sum is divided by the number of rows."""
    n_rows = row_hi - row_lo + 1
    if n_rows <= 0:
        return 0.0, 0.0
    w = half.shape[1] // 2
    ax = 0.0
    ay = 0.0
    i = np.searchsorted(lit[:n_lit], row_lo * w)
    stop = (row_hi + 1) * w
    while i < n_lit and lit[i] < stop:
        base = (lit[i] // w) * w
        row_end = base + w
        first_start = -1
        first_len = 0
        start = lit[i] - base
        length = 1
        i += 1
        while i < n_lit and lit[i] < row_end:
            if lit[i] == lit[i - 1] + 1:
                length += 1
            else:
                if first_start < 0:
                    first_start, first_len = start, length
                else:
                    px, py = run_push(start, length, s_rep, exponent, half)
                    ax += px
                    ay += py
                start = lit[i] - base
                length = 1
            i += 1
        if first_start == 0 and start + length == w:  # the seam joins the first and last
            length += first_len
            first_start = -1
        elif length == w:
            continue  # the whole row
        if first_start >= 0:
            px, py = run_push(first_start, first_len, s_rep, exponent, half)
            ax += px
            ay += py
        px, py = run_push(start, length, s_rep, exponent, half)
        ax += px
        ay += py
    return ax / n_rows, ay / n_rows


@njit(cache=True)
def near_law(
    lit: NDArray[np.int32], n_lit: int, depth: NDArray[np.float64], row_lo: int, row_hi: int,
    s_rep: float, exponent: float, inv_reach: float, lookahead: float, vx: float, vy: float,
    cos_p: NDArray[np.float64], sin_p: NDArray[np.float64],
) -> tuple[float, float]:
    """The near law's (x, y) in L (m/s²) from one class's lit pixels lit[:n_lit] (rising) and
    their hit distances depth[k] (m): every pixel in rows row_lo..row_hi pushes
    s_rep·dφ·max(1/max(t', NEAR_MIN) - inv_reach, 0)^exponent horizontally away from its
    azimuth φ (dφ = 2π/w), the sum divided by the number of rows; t' = t - lookahead·u, u =
    max(vx cos φ + vy sin φ, 0) the observer's speed (m/s, L) toward the pixel."""
    n_rows = row_hi - row_lo + 1
    if n_rows <= 0:
        return 0.0, 0.0
    w = cos_p.shape[0]
    ax = 0.0
    ay = 0.0
    i = np.searchsorted(lit[:n_lit], row_lo * w)
    stop = (row_hi + 1) * w
    cube = exponent == 3.0
    while i < n_lit and lit[i] < stop:
        k = lit[i]
        i += 1
        c = k % w
        t = depth[k]
        if lookahead > 0.0:
            u = vx * cos_p[c] + vy * sin_p[c]
            if u > 0.0:
                t -= lookahead * u
        g = 1.0 / max(t, NEAR_MIN) - inv_reach
        if g <= 0.0:
            continue
        push = g * g * g if cube else g**exponent
        ax -= push * cos_p[c]
        ay -= push * sin_p[c]
    scale = s_rep * (2.0 * math.pi / w) / n_rows
    return scale * ax, scale * ay
