"""The direct, obviously-correct version of the observation and the visual controller.

Written straight from docs/model.md's observation and visual controller: every pixel is
tested against every neighbour, in plain numpy, with no bounding boxes and no tricks. It is
the oracle the fast numba kernels are checked against (pixel for pixel) and the baseline of
bench/bench_core.py; only tests and benchmarks call it. Frames: everything in the
observer's local frame L.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def pixel_angles(resolution: tuple[int, int]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """θ(r) = π/2 - π r / (h - 1) for every row and φ(c) = 2π c / w for every column (rad)."""
    h, w = resolution
    theta = np.pi / 2 - np.pi * np.arange(h, dtype=np.float64) / (h - 1)
    phi = 2 * np.pi * np.arange(w, dtype=np.float64) / w
    return theta, phi


def pixel_directions(resolution: tuple[int, int]) -> NDArray[np.float64]:
    """Unit vector d of every pixel, shape (h, w, 3): (cos θ cos φ, cos θ sin φ, sin θ)."""
    theta, phi = pixel_angles(resolution)
    cos_t, sin_t = np.cos(theta)[:, None], np.sin(theta)[:, None]
    cos_p, sin_p = np.cos(phi)[None, :], np.sin(phi)[None, :]
    h, w = resolution
    d = np.empty((h, w, 3))
    d[..., 0] = cos_t * cos_p
    d[..., 1] = cos_t * sin_p
    d[..., 2] = np.broadcast_to(sin_t, (h, w))
    return d


def reference_render(
    neighbours: ArrayLike, radius: float = 0.5, resolution: tuple[int, int] = (181, 360)
) -> NDArray[np.bool_]:
    """V[r, c] = 1 when the ray along pixel (r, c) hits some neighbour sphere of radius R.

    Hit: d·c > 0 and |c|² - (d·c)² <= R²; inside a sphere (|c| <= R): the hemisphere d·c >= 0.
    """
    d = pixel_directions(resolution)
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    image = np.zeros(resolution, dtype=bool)
    r2 = radius * radius
    for cx, cy, cz in np.asarray(neighbours, dtype=np.float64).reshape(-1, 3):
        c2 = cx * cx + cy * cy + cz * cz
        dot = dx * cx + dy * cy + dz * cz
        if c2 <= r2:
            image |= dot >= 0.0
        else:
            image |= (dot > 0.0) & (c2 - dot * dot <= r2)
    return image


def reference_edges(image: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """edge: lit pixel with a dark 4-neighbour; azimuth wraps, rows past the poles do not exist."""
    lit = np.asarray(image, dtype=bool)
    dark_left = ~np.roll(lit, 1, axis=1)
    dark_right = ~np.roll(lit, -1, axis=1)
    dark_up = np.zeros_like(lit)
    dark_up[1:] = ~lit[:-1]
    dark_down = np.zeros_like(lit)
    dark_down[:-1] = ~lit[1:]
    return lit & (dark_left | dark_right | dark_up | dark_down)


def reference_acceleration(
    image: ArrayLike, s_rep: float = 80.0, s_att: float = 2.7, response: str = "spherical"
) -> NDArray[np.float64]:
    """a_vis = S_rep Δα² Σ V r_rep cos θ + S_att Δα Σ edge r_att cos θ, in L (m/s²)."""
    lit = np.asarray(image, dtype=bool)
    h, w = lit.shape
    theta, phi = pixel_angles((h, w))
    t, p = np.meshgrid(theta, phi, indexing="ij")
    if response == "spherical":
        r_rep = -np.stack([np.cos(p) * np.cos(t), np.sin(p) * np.cos(t), np.sin(t)], axis=-1)
        r_att = -r_rep
    elif response == "planar":
        r_rep = -np.stack([np.cos(p), np.sin(p), np.zeros_like(p)], axis=-1)
        r_att = np.stack([np.cos(p), np.sin(p), np.sin(t)], axis=-1)
    else:
        raise ValueError(f"unknown response {response!r}")
    weight = np.cos(t)[..., None]
    d_alpha = 2 * np.pi / w
    f_rep = d_alpha**2 * np.sum(lit[..., None] * r_rep * weight, axis=(0, 1))
    f_att = d_alpha * np.sum(reference_edges(lit)[..., None] * r_att * weight, axis=(0, 1))
    return np.asarray(s_rep * f_rep + s_att * f_att, dtype=np.float64)
