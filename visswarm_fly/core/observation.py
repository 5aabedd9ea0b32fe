"""The observation of docs/model.md section 2: what one agent sees of its neighbours.

`neighbours_in_view` decides which neighbours are drawn (noise, range limit, blind spots);
`render_observation` draws them as spheres of radius R into the binary image V(θ, φ).
Frame: the observer's local frame L (W rotated by its heading, centred on it); metres.
Image: h rows × w columns, row r ↦ θ = π/2 - π r/(h-1) (row 0 straight up), column
c ↦ φ = 2π c/w (column 0 along +x of L).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core import kernels
from visswarm_fly.core.params import ObservationConfig

# Blind spots on the neighbour's centre direction (rad), docs/model.md section 2.
VERTICAL_LIMIT = np.pi / 4  # `vertical`: keep θ ∈ [-π/4, π/4]
UVDAR_GAPS = ((1.40, 1.75), (4.54, 4.89))  # `uvdar`: also drop these φ ∈ [0, 2π) intervals
_UVDAR_GAPS_ARRAY = np.array(UVDAR_GAPS, dtype=np.float64)


def check_resolution(resolution: tuple[int, int]) -> tuple[int, int]:
    """(h, w) as ints, h >= 2 (θ needs two rows), w >= 1 and h·w < 2³¹ (the kernels index
    pixels with int32); else ValueError."""
    if len(resolution) != 2:
        raise ValueError(f"resolution must be (h, w), got {resolution}")
    h, w = int(resolution[0]), int(resolution[1])
    if h < 2 or w < 1 or h * w >= 2**31:
        raise ValueError(f"resolution must be (h >= 2, w >= 1), got {tuple(resolution)}")
    return h, w


def as_centres(points: ArrayLike) -> NDArray[np.float64]:
    """Neighbour centres as a C-contiguous (N, 3) float64 array (ValueError on another shape)."""
    if (
        isinstance(points, np.ndarray)
        and points.dtype == np.float64
        and points.ndim == 2
        and points.shape[1] == 3
        and points.flags.c_contiguous
    ):
        return points  # already in kernel form: the fast path of every control step
    centres = np.ascontiguousarray(points, dtype=np.float64)
    if centres.size == 0:
        return np.zeros((0, 3))
    if centres.ndim != 2 or centres.shape[1] != 3:
        raise ValueError(f"neighbour centres must have shape (N, 3), got {centres.shape}")
    return centres


def render_observation(
    neighbours: ArrayLike, radius: float = 0.5, resolution: tuple[int, int] = (181, 360)
) -> NDArray[np.bool_]:
    """The binary image V (h, w) of neighbour spheres centred at `neighbours` (N, 3) in L.

    A pixel is lit when its ray d hits a sphere: d·c > 0 and |c|² - (d·c)² <= R²; when the
    observer is inside a sphere (|c| <= R) that sphere covers the hemisphere d·c >= 0.
    Non-finite centres light nothing. `radius` R in metres, >= 0.
    """
    h, w = check_resolution(resolution)
    if not radius >= 0.0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    flat = np.zeros(h * w, dtype=np.uint8)
    kernels.render_image(as_centres(neighbours), float(radius), *kernels.pixel_tables(h, w), flat)
    return flat.view(np.bool_).reshape(h, w)


def visible_mask(offsets_local: ArrayLike, config: ObservationConfig) -> NDArray[np.bool_]:
    """(N,) True for the neighbours the agent can see: finite, within `config.range` (centre
    distance, inclusive) and outside the blind spots (tested on the centre direction in L)."""
    try:
        blind_spots = kernels.BLIND_SPOT_CODES[config.blind_spots]
    except KeyError:
        raise ValueError(f"unknown blind_spots {config.blind_spots!r}") from None
    max_range = np.inf if config.range is None else float(config.range)
    centres = as_centres(offsets_local)
    keep = np.empty(centres.shape[0], dtype=np.bool_)
    kernels.view_mask(centres, max_range, blind_spots, VERTICAL_LIMIT, _UVDAR_GAPS_ARRAY, keep)
    return keep


def add_position_noise(
    offsets_local: ArrayLike, noise_std: float, rng: np.random.Generator | None
) -> NDArray[np.float64]:
    """The offsets (N, 3) displaced by independent N(0, noise_std²) per axis (m) from `rng`.

    With noise_std == 0 the offsets come back unchanged and `rng` is not touched.
    """
    c = as_centres(offsets_local)
    if noise_std <= 0.0:
        return c
    if rng is None:
        raise ValueError("noise_std > 0 needs a numpy.random.Generator")
    return c + rng.normal(0.0, noise_std, size=c.shape)


def neighbours_in_view(
    offsets_local: ArrayLike, config: ObservationConfig, rng: np.random.Generator | None = None
) -> NDArray[np.float64]:
    """The neighbour centres (M, 3) in L to draw, from all neighbour offsets (N, 3) in L.

    Order of docs/model.md, 2: Gaussian noise (std `config.noise_std` per axis, only when > 0,
    drawn from the caller's `rng`), then the range limit and the blind-spot filters on the
    noisy centre. Non-finite rows are dropped. Rows keep their order.
    """
    noisy = add_position_noise(offsets_local, config.noise_std, rng)
    return np.ascontiguousarray(noisy[visible_mask(noisy, config)])
