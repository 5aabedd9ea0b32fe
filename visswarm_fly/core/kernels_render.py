"""Drawing neighbour spheres row by row: each row's lit pixels are one azimuth interval.

For a neighbour centred at c in L (ρ = hypot(cx, cy), azimuth φc) and an image row at
elevation θ, a pixel direction d(θ, φ) has

    d·c = ρ cos θ cos(φ - φc) + sin θ cz,

and the model's rule lights it when d·c > 0 and |c|² - (d·c)² <= R², i.e. (outside the
sphere, |c| > R) when d·c >= T = sqrt(|c|² - R²); inside the sphere (|c| <= R) when
d·c >= T = 0. Either way the rule is a threshold on d·c, and d·c is a cosine of φ - φc: along
a row it rises monotonically from its minimum (at φc + π) to its maximum (at φc) and falls
again. So the lit pixels of a row are ONE circular interval of columns (possibly empty or
the whole row), centred on φc, with half-width

    Δφ = acos(u),   u = (T - sin θ cz) / (ρ cos θ)

(empty when u > 1, the whole row when u < -1). The same holds for the floating-point rule:
each rounding step is monotone and the rounding error of d·c (~1e-16 relative) is far below
the change of d·c between neighbouring columns (>= ~(2π/w)²/2 relative, 1.5e-4 at w = 360),
except between the two columns straddling the maximum or the minimum, where a swap does
not break the interval.

Per row the interval comes from the formula, then the EXACT per-pixel rule (the
reference's floating-point expression, term for term) checks its two ends: the first and
last columns must be lit and the columns just outside them dark. That fixes the interval
exactly (one interval, so lit ends with dark outsides are its ends), so the image is
bit-identical to the reference (visswarm_fly/core/reference.py). In the rare case the check fails
(a pixel centre within rounding of the rim), or the formula says "empty" or "whole row",
the row is settled by the exact rule alone: the maximum of d·c lies at the column nearest φc
or its neighbour on φc's side, so if both are dark the row is empty, otherwise the interval
is walked pixel by pixel from the lit one. Rows where ρ cos θ is tiny (a pole row, a
neighbour straight above or below) are scanned whole with the exact rule: there d·c barely
changes along the row and the interval argument is not worth trusting.

Rows: the cap spans elevations θc ± α with α = asin(R/|c|) <= R/sqrt(|c|² - R²) = tan α
(no asin needed), plus a margin of 1e-6 rad for the rounding of the rule near the rim
(at most ~sqrt(7 ε) ≈ 4e-8 rad). Inside a sphere every row is drawn (a hemisphere).

No fastmath: reassociation or fused multiply-add in the pixel rule would flip pixels on the
silhouette boundary and break bit-identity with the reference.

Images are flat uint8 arrays of length h·w, index k = r·w + c; tables as `kernels.pixel_tables`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.jit.compiler import njit

# Below this ρ cos θ / |c| a row is scanned whole with the exact rule (see the docstring).
_FLAT_ROW = 1e-6
# Elevation margin (rad) of a cap's row range: far above the rule's rounding at the rim
# (~4e-8 rad) plus the error of `_atan2` (< 1.7e-6 rad, bounded here by 1e-5).
_ROW_MARGIN = 1e-6 + 1e-5


@njit(cache=True)
def _atan2(y: float, x: float) -> float:
    """atan2(y, x) within 1.7e-6 rad (measured on 2·10⁶ directions), 5x faster than libm's
    (two per neighbour were a sixth of the drawing). Used only where an error this small is
    harmless: the row range (widened by `_ROW_MARGIN`) and the azimuth φc, which places the
    formula's interval (checked by the exact rule) and picks the two columns bracketing the
    maximum of d·c (right for any error below half a column: 1e-4 columns at w = 360).
    Octant reduction, then a degree-11 odd polynomial for atan on [0, 1]."""
    ax = abs(x)
    ay = abs(y)
    big = max(ax, ay)
    if big == 0.0:
        return 0.0
    a = min(ax, ay) / big
    s = a * a
    r = a * (
        0.99997726
        + s
        * (-0.33262347 + s * (0.19354346 + s * (-0.11643287 + s * (0.05265332 - s * 0.0117212))))
    )
    if ay > ax:
        r = 0.5 * math.pi - r
    if x < 0.0:
        r = math.pi - r
    return -r if y < 0.0 else r


@njit(cache=True)
def _is_lit(
    c: int, ct: float, st: float, cx: float, cy: float, cz: float, c2: float, r2: float,
    inside: bool, cos_p: NDArray[np.float64], sin_p: NDArray[np.float64],
) -> bool:
    """The model's rule for the pixel in column c (any integer: wrapped into 0..w-1) of the row
    (cos θ, sin θ) = (ct, st), with the reference's floating-point expression term for term."""
    w = cos_p.shape[0]
    while c < 0:
        c += w
    while c >= w:
        c -= w
    dot = (ct * cos_p[c]) * cx + (ct * sin_p[c]) * cy + st * cz
    if inside:
        return dot >= 0.0
    return dot > 0.0 and c2 - dot * dot <= r2


@njit(cache=True)
def _acos(u: float) -> float:
    """acos u for u in (-1, 1): near 1 (a narrow interval, the common case) from the series
    acos(1 - v) = sqrt(2v) (1 + v/12 + 3v²/160 + 5v³/896 + ...), relative error < 2e-8 for
    v < 0.05 (plenty: the exact rule checks the ends), else libm's (slower) acos."""
    v = 1.0 - u
    if v < 0.05:
        return math.sqrt(2.0 * v) * (1.0 + v * (1.0 / 12.0 + v * (3.0 / 160.0 + v * (5.0 / 896.0))))
    return math.acos(u)


@njit(cache=True)
def _fill(
    img: NDArray[np.uint8], lit: NDArray[np.int32], n_lit: int, base: int, first: int,
    count: int, w: int,
) -> int:
    """Light `count` (<= w) columns of the row starting at img[base] from column `first` (any
    integer) rightwards, wrapping at the seam; append newly lit pixels to lit; return the
    new n_lit."""
    while first < 0:
        first += w
    while first >= w:
        first -= w
    end = first + count  # exclusive; beyond w the run continues at column 0
    for k in range(base + first, base + min(end, w)):
        if img[k] == 0:
            img[k] = 1
            lit[n_lit] = k
            n_lit += 1
    for k in range(base, base + end - w):
        if img[k] == 0:
            img[k] = 1
            lit[n_lit] = k
            n_lit += 1
    return n_lit


@njit(cache=True)
def render_neighbours(
    img: NDArray[np.uint8],
    lit: NDArray[np.int32],
    n_lit: int,
    centres: NDArray[np.float64],
    start: int,
    stop: int,
    radius: float,
    sin_t: NDArray[np.float64],
    cos_t: NDArray[np.float64],
    cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64],
) -> int:
    """Light the pixels of the neighbours centres[start:stop] (in L, m); return the new n_lit.

    Every newly lit pixel is appended to `lit` (each once: only when it turns on), so the
    caller can react to and clear exactly those. A non-finite centre lights nothing (as in
    the reference, where every comparison fails). All neighbours are drawn in this one call:
    numba function calls pass every array with a reference-count increment, which costs more
    than the pixels of a far neighbour.
    """
    h = sin_t.shape[0]
    w = cos_p.shape[0]
    r2 = radius * radius
    rows_per_rad = (h - 1) / math.pi
    cols_per_rad = w / (2.0 * math.pi)
    for j in range(start, stop):
        cx = centres[j, 0]
        cy = centres[j, 1]
        cz = centres[j, 2]
        c2 = cx * cx + cy * cy + cz * cz
        if not (c2 < np.inf):
            continue
        inside = c2 <= r2
        rho2 = cx * cx + cy * cy
        rho = math.sqrt(rho2)
        flat = rho2 <= (_FLAT_ROW * _FLAT_ROW) * c2  # straight above or below (or at the observer)
        if inside:
            threshold = 0.0  # the hemisphere d·c >= 0
            row_lo = 0
            row_hi = h - 1
        else:
            threshold = math.sqrt(c2 - r2)  # > 0 here
            theta_c = _atan2(cz, rho)
            reach = min(radius / threshold + _ROW_MARGIN, math.pi)  # >= α + margin
            row_lo = max(math.ceil((math.pi / 2 - theta_c - reach) * rows_per_rad), 0)
            row_hi = min(math.floor((math.pi / 2 - theta_c + reach) * rows_per_rad), h - 1)
        # The column nearest the azimuth φc (the row's maximum of d·c) and its neighbour on
        # φc's side: the maximum is at one of the two.
        x_c = _atan2(cy, cx) * cols_per_rad  # φc in columns, in [-w/2, w/2]
        peak = round(x_c)
        peak_side = peak + 1 if x_c > peak else peak - 1
        for r in range(row_lo, row_hi + 1):
            ct = cos_t[r]
            st = sin_t[r]
            base = r * w
            denom = ct * rho
            if flat or ct <= _FLAT_ROW:
                for c in range(w):
                    k = base + c
                    if img[k] == 0 and _is_lit(c, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p):
                        img[k] = 1
                        lit[n_lit] = k
                        n_lit += 1
                continue
            u = (threshold - st * cz) / denom  # cos Δφ at the interval's ends
            if -1.0 < u < 1.0:
                half = _acos(u) * cols_per_rad
                lo = math.ceil(x_c - half)
                hi = math.floor(x_c + half)
                if lo <= hi and hi - lo + 1 < w:
                    # The formula's interval, kept when the exact rule confirms both ends.
                    # All four evaluated, then one well-predicted branch (not four).
                    first_lit = _is_lit(lo, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p)
                    last_lit = _is_lit(hi, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p)
                    before = _is_lit(lo - 1, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p)
                    after = _is_lit(hi + 1, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p)
                    ends_ok = (first_lit & last_lit) > (before | after)
                    if ends_ok:
                        n_lit = _fill(img, lit, n_lit, base, lo, hi - lo + 1, w)
                        continue
            # The exact rule alone: start at the maximum, walk out to both ends.
            if _is_lit(peak, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p):
                seed = peak
            elif _is_lit(peak_side, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p):
                seed = peak_side
            else:
                continue  # the maximum is dark: the row is empty
            lo = seed
            while seed - lo < w - 1 and _is_lit(
                lo - 1, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p
            ):
                lo -= 1
            hi = seed
            while hi - lo < w - 1 and _is_lit(
                hi + 1, ct, st, cx, cy, cz, c2, r2, inside, cos_p, sin_p
            ):
                hi += 1
            n_lit = _fill(img, lit, n_lit, base, lo, hi - lo + 1, w)
    return n_lit
