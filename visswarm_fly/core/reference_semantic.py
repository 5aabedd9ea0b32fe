"""The direct, obviously-correct semantic image: every pixel's ray against every primitive.

For each primitive a whole (h, w) image of hit distances t along the ray (inf: miss), in
plain numpy, with the same floating-point expressions as visswarm_fly/core/kernels_semantic
(term for term, so the fast kernel must match it pixel for pixel); then per pixel the class
of least t, ties to the lower code (peer 1, obstacle 2, outsider 3). No bounding boxes, no
intervals, no tricks. Only tests and benchmarks use it (the package never calls it).

Rays: d_L = (cos θ cos φ, cos θ sin φ, sin θ) in the observer's frame L; in W the same ray
is d_W = (cos θ cW, cos θ sW, sin θ), cW = cψ cos φ - sψ sin φ, sW = sψ cos φ + cψ sin φ.
Vertical prisms (cylinders, boxes) are crossed by the horizontal distance s along (cW, sW):
the column's footprint interval [sa, sb], the row's heights s·tan θ against [bottom, top],
t = s_entry / cos θ.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core.reference import pixel_angles

Image = NDArray[np.float64]


def tables(h: int, w: int, heading: float) -> tuple[Image, ...]:
    """(cos θ, sin θ, tan θ) as (h, 1) and (cos φ, sin φ, cW, sW) as (1, w)."""
    theta, phi = pixel_angles((h, w))
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(phi), np.sin(phi)
    cpsi, spsi = math.cos(heading), math.sin(heading)
    cw = cpsi * cp - spsi * sp
    sw = spsi * cp + cpsi * sp
    return (
        ct[:, None],
        st[:, None],
        (st / ct)[:, None],
        cp[None, :],
        sp[None, :],
        cw[None, :],
        sw[None, :],
    )


def sphere_t(ct: Image, st: Image, cc: Image, sc: Image, c: ArrayLike, radius: float) -> Image:
    """Hit distance of every ray (ct·cc, ct·sc, st) on the sphere centred at c (relative to the
    observer): lit when d·c > 0 and |c|² - (d·c)² <= R² (t = d·c - sqrt(R² - that));
    inside (|c| <= R) the hemisphere d·c >= 0 at t = 0."""
    cx, cy, cz = (float(v) for v in np.asarray(c, dtype=np.float64))
    c2 = cx * cx + cy * cy + cz * cz
    r2 = radius * radius
    dot = (ct * cc) * cx + (ct * sc) * cy + st * cz
    t = np.full(dot.shape, np.inf)
    if c2 <= r2:
        t[dot >= 0.0] = 0.0
        return t
    m = c2 - dot * dot
    hit = (dot > 0.0) & (m <= r2)
    t[hit] = (dot - np.sqrt(np.where(hit, r2 - m, 0.0)))[hit]
    return t


def cylinder_columns(
    cw: Image, sw: Image, ox: float, oy: float, radius: float
) -> tuple[Image, Image]:
    """Per column, [sa, sb] of horizontal distance inside the circle of the axis at -(ox, oy)
    (observer minus axis = (ox, oy)); sa > sb where the column misses."""
    q = ox * ox + oy * oy - radius * radius
    a = cw * cw + sw * sw
    b = ox * cw + oy * sw
    disc = b * b - a * q
    root = np.sqrt(np.maximum(disc, 0.0))
    s1 = (-b + root) / a
    s0 = np.maximum((-b - root) / a, 0.0)
    miss = (disc < 0.0) | (s1 < 0.0)
    return np.where(miss, np.inf, s0), np.where(miss, -np.inf, s1)


def _slab(d: Image, lo: float, hi: float) -> tuple[Image, Image]:
    """Along one axis: (entry, exit) of s for the slab [lo, hi] (relative to the observer)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = lo / d
        tb = hi / d
    inside = lo <= 0.0 <= hi
    enter = np.where(d == 0.0, -np.inf if inside else np.inf, np.minimum(ta, tb))
    leave = np.where(d == 0.0, np.inf if inside else -np.inf, np.maximum(ta, tb))
    return enter, leave


def box_columns(
    cw: Image, sw: Image, x0: float, x1: float, y0: float, y1: float
) -> tuple[Image, Image]:
    """Per column, [sa, sb] of horizontal distance inside the rectangle [x0, x1] × [y0, y1]
    (relative to the observer), by the slab method; sa > sb where the column misses."""
    ex, lx = _slab(cw, x0, x1)
    ey, ly = _slab(sw, y0, y1)
    s_in = np.maximum(ex, ey)
    s_out = np.minimum(lx, ly)
    miss = (s_in > s_out) | (s_out < 0.0)
    return np.where(miss, np.inf, np.maximum(s_in, 0.0)), np.where(miss, -np.inf, s_out)


def prism_t(sa: Image, sb: Image, tau: Image, ct: Image, zb: float, zt: float) -> Image:
    """Hit distance of every ray: the heights s·τ over the column's [sa, sb] meet [zb, zt];
    the entry is sa when its height is inside, else where the ray crosses the cap it meets."""
    shape = np.broadcast_shapes(sa.shape, tau.shape)
    sa, sb, tau, ct = (np.broadcast_to(x, shape) for x in (sa, sb, tau, ct))
    valid = sa <= sb
    sa_ = np.where(valid, sa, 0.0)
    sb_ = np.where(valid, sb, 0.0)
    za = sa_ * tau
    zc = sb_ * tau
    hit = valid & ~((np.minimum(za, zc) > zt) | (np.maximum(za, zc) < zb))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where((zb <= za) & (za <= zt), sa_, np.where(tau > 0.0, zb / tau, zt / tau))
        t = s / ct
    return np.where(hit, t, np.inf)


def reference_semantic(
    peers: ArrayLike, peer_radius: float, outsiders: ArrayLike, outsider_radii: ArrayLike,
    cylinders: ArrayLike, boxes: ArrayLike, spheres: ArrayLike, position: ArrayLike,
    heading: float, obstacle_range: float | None, resolution: tuple[int, int] = (181, 360),
) -> NDArray[np.uint8]:
    """The semantic image (h, w) of class codes: per pixel the class of the nearest hit."""
    return reference_semantic_depth(
        peers, peer_radius, outsiders, outsider_radii, cylinders, boxes, spheres, position,
        heading, obstacle_range, resolution,
    )[0]


def reference_semantic_depth(
    peers: ArrayLike, peer_radius: float, outsiders: ArrayLike, outsider_radii: ArrayLike,
    cylinders: ArrayLike, boxes: ArrayLike, spheres: ArrayLike, position: ArrayLike,
    heading: float, obstacle_range: float | None, resolution: tuple[int, int] = (181, 360),
) -> tuple[NDArray[np.uint8], Image]:
    """(the semantic image, the (h, w) hit distance of the nearest obstacle within the range
    (inf: none)): the renderer's depth where the image shows an obstacle."""
    h, w = resolution
    ct, st, tau, cp, sp, cw, sw = tables(h, w, heading)
    px, py, pz = (float(v) for v in np.asarray(position, dtype=np.float64))
    cut = math.inf if obstacle_range is None else float(obstacle_range)
    best = {cls: np.full((h, w), np.inf) for cls in (1, 2, 3)}

    def add(cls: int, t: Image, cut_here: float = math.inf) -> None:
        best[cls] = np.minimum(best[cls], np.where(t <= cut_here, t, np.inf))

    for c in np.asarray(peers, dtype=np.float64).reshape(-1, 3):
        add(1, sphere_t(ct, st, cp, sp, c, peer_radius))
    radii = np.asarray(outsider_radii, dtype=np.float64).reshape(-1)
    for c, rad in zip(np.asarray(outsiders, dtype=np.float64).reshape(-1, 3), radii, strict=True):
        add(3, sphere_t(ct, st, cp, sp, c, float(rad)))
    for sx, sy, sz, rad in np.asarray(spheres, dtype=np.float64).reshape(-1, 4):
        rel = (float(sx) - px, float(sy) - py, float(sz) - pz)
        add(2, sphere_t(ct, st, cw, sw, rel, float(rad)), cut)
    for cx, cy, rad, bottom, top in np.asarray(cylinders, dtype=np.float64).reshape(-1, 5):
        sa, sb = cylinder_columns(cw, sw, px - float(cx), py - float(cy), float(rad))
        add(2, prism_t(sa, sb, tau, ct, float(bottom) - pz, float(top) - pz), cut)
    for b in np.asarray(boxes, dtype=np.float64).reshape(-1, 6):
        x0, y0, z0, x1, y1, z1 = (float(v) for v in b)
        sa, sb = box_columns(cw, sw, x0 - px, x1 - px, y0 - py, y1 - py)
        add(2, prism_t(sa, sb, tau, ct, z0 - pz, z1 - pz), cut)
    image = np.zeros((h, w), dtype=np.uint8)
    nearest = np.full((h, w), np.inf)
    for cls in (1, 2, 3):  # strict <: on a tie the lower class, already there, stays
        closer = best[cls] < nearest
        image[closer] = cls
        nearest = np.where(closer, best[cls], nearest)
    return image, best[2]
