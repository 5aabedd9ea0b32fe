"""The semantic image's response laws, one per class (docs/model.md, "Obstacles and outsiders").

`respond` sorts the pixels of a flat semantic image (class codes, `core.semantic`) into per-
class lists in one scan, then answers the peers with their law (`_area_law`, the terms of
`kernels.react_lit`) and each world class by the law of its `ClassResponse`: "area" the
peers' law with the class's gains, "width" and "near" (`kernels_semantic.width_law`,
`near_law`) a horizontal push from the rows within the class's band of the horizon.
`law_table` turns the two classes' responses into the (2, 8) table `respond` reads.
Output in L, m/s². No I/O, no clock.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from visswarm_fly.core import kernels_semantic
from visswarm_fly.core.params import ClassResponse
from visswarm_fly.jit.compiler import njit

LAW_CODES = {"area": 1, "width": 2, "near": 3}


@njit(cache=True)
def _area_law(
    img: NDArray[np.uint8], lit: NDArray[np.int32], n_lit: int, code: int,
    sin_t: NDArray[np.float64], cos_t: NDArray[np.float64], cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64], s_rep: float, s_att: float, response: int,
) -> tuple[float, float, float]:
    """The peers' law (`kernels.react_lit`, term for term) on the pixels lit[:n_lit] of class
    `code`, an edge being a pixel with a 4-neighbour of another class: for code 1 on a
    peers-only image it is today's a_vis bit for bit."""
    h = sin_t.shape[0]
    w = cos_p.shape[0]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    for i in range(n_lit):
        k = lit[i]
        r = k // w
        c = k - r * w
        row = k - c
        up = int(img[k - w] == code) if r > 0 else 1
        down = int(img[k + w] == code) if r < h - 1 else 1
        left = int(img[row + c - 1] == code) if c > 0 else int(img[row + w - 1] == code)
        right = int(img[row + c + 1] == code) if c < w - 1 else int(img[row] == code)
        edge = 1.0 - float(up & down & left & right)
        ct = cos_t[r]
        if response == 0:
            vx = ct * cos_p[c] * ct
            vy = ct * sin_p[c] * ct
            vz = sin_t[r] * ct
            a2 += vz
        else:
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


@lru_cache(maxsize=16)
def half_columns(w: int) -> NDArray[np.float64]:
    """(cos, sin) of the azimuth of every half column, φ = π m / w, m = 0..2w-1: (2, 2w)."""
    phi = np.pi * np.arange(2 * w, dtype=np.float64) / w
    table = np.ascontiguousarray(np.stack([np.cos(phi), np.sin(phi)]))
    table.flags.writeable = False
    return table


@njit(cache=True)
def respond(
    img: NDArray[np.uint8], words: NDArray[np.uint64], lits: NDArray[np.int32],
    sin_t: NDArray[np.float64], cos_t: NDArray[np.float64], cos_p: NDArray[np.float64],
    sin_p: NDArray[np.float64], response: int, s_rep: float, s_att: float,
    laws: NDArray[np.float64], half: NDArray[np.float64], depth: NDArray[np.float64],
    vx: float, vy: float,
) -> tuple[float, float, float]:
    """a in L (m/s²) of the flat semantic image: one scan sorts the pixels into per-class
    lists (lits (3, h·w) scratch; `words`: the image as uint64 to skip dark ones), then the
    peers' law and each class's law. laws (2, 8): per class (obstacle, outsider) [law code
    (0 none, 1 area, 2 width, 3 near), s_rep, s_att, exponent, first band row, last band
    row, 1/range (1/m, 0 = none), lookahead (s)]; depth (flat): the obstacle pixels' hit
    distances, (vx, vy): the observer's velocity in L (m/s), both for the near law."""
    counts = np.zeros(4, dtype=np.int64)
    for i in range(words.shape[0]):
        if words[i] != 0:
            for k in range(8 * i, 8 * i + 8):
                v = img[k]
                if 0 < v < 4:
                    lits[v - 1, counts[v]] = k
                    counts[v] += 1
    for k in range(8 * words.shape[0], img.shape[0]):
        v = img[k]
        if 0 < v < 4:
            lits[v - 1, counts[v]] = k
            counts[v] += 1
    ax, ay, az = _area_law(
        img, lits[0], counts[1], 1, sin_t, cos_t, cos_p, sin_p, s_rep, s_att, response
    )
    for m in range(2):
        law = laws[m, 0]
        n = counts[m + 2]
        if law == 0.0 or n == 0:
            continue
        if law == 1.0:
            b = _area_law(
                img,
                lits[m + 1],
                n,
                m + 2,
                sin_t,
                cos_t,
                cos_p,
                sin_p,
                laws[m, 1],
                laws[m, 2],
                response,
            )
            ax += b[0]
            ay += b[1]
            az += b[2]
        elif law == 3.0:
            if depth.shape[0] == 0:  # obstacle pixels but no depth: the caller raises
                return math.nan, math.nan, math.nan
            bx, by = kernels_semantic.near_law(
                lits[m + 1], n, depth, int(laws[m, 4]), int(laws[m, 5]), laws[m, 1],
                laws[m, 3], laws[m, 6], laws[m, 7], vx, vy, cos_p, sin_p,
            )
            ax += bx
            ay += by
        else:
            bx, by = kernels_semantic.width_law(
                lits[m + 1], n, int(laws[m, 4]), int(laws[m, 5]), laws[m, 1], laws[m, 3], half
            )
            ax += bx
            ay += by
    return ax, ay, az


@lru_cache(maxsize=32)
def band_rows(h: int, band: float) -> tuple[int, int]:
    """(first, last) row with |θ| <= band (rad, within 1e-9 so that a band of a whole number
    of rows keeps its edge rows despite rounding); first > last when none."""
    theta = np.pi / 2 - np.pi * np.arange(h, dtype=np.float64) / (h - 1)
    inside = np.nonzero(np.abs(theta) <= band + 1e-9)[0]
    if inside.size == 0:
        return 1, 0
    return int(inside[0]), int(inside[-1])


@lru_cache(maxsize=64)
def _laws(obstacle: ClassResponse | None, outsider: ClassResponse | None, h: int
          ) -> NDArray[np.float64]:
    """The `respond` law table (2, 8) of the two classes (read-only, cached)."""
    if outsider is not None and outsider.law == "near":
        raise ValueError("law 'near' needs hit distances: obstacles only")
    laws = np.array([_law_row(obstacle, h), _law_row(outsider, h)])
    laws.flags.writeable = False
    return laws


def _law_row(cfg: ClassResponse | None, h: int) -> tuple[float, ...]:
    if cfg is None:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    try:
        law = LAW_CODES[cfg.law]
    except KeyError:
        raise ValueError(f"law must be 'area', 'width' or 'near', got {cfg.law!r}") from None
    lo, hi = band_rows(h, float(cfg.band)) if law >= 2 else (0, -1)
    inv_reach = 0.0 if cfg.range is None else 1.0 / float(cfg.range)
    return (float(law), float(cfg.s_rep), float(cfg.s_att), float(cfg.exponent), lo, hi,
            inv_reach, float(cfg.lookahead))


# The law table of (obstacle, outsider, h) by identity (hashing two dataclasses per call
# costs more than the width law); each entry keeps its two objects, so ids stay theirs.
_LAWS_BY_ID: dict[
    tuple[int, int, int], tuple[ClassResponse | None, ClassResponse | None, NDArray[np.float64]]
] = {}


def law_table(
    obstacle: ClassResponse | None, outsider: ClassResponse | None, h: int
) -> NDArray[np.float64]:
    """The `respond` law table (2, 8) of the obstacle and outsider classes for an image of
    h rows (read-only; cached by the responses' identity)."""
    key = (id(obstacle), id(outsider), h)
    cached = _LAWS_BY_ID.get(key)
    if cached is None or cached[0] is not obstacle or cached[1] is not outsider:
        cached = (obstacle, outsider, _laws(obstacle, outsider, h))
        if len(_LAWS_BY_ID) > 64:
            _LAWS_BY_ID.clear()
        _LAWS_BY_ID[key] = cached
    return cached[2]


__all__ = ["LAW_CODES", "band_rows", "half_columns", "law_table", "respond"]
