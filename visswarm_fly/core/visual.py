"""The visual controller of docs/model.md section 3: an image V in, an acceleration in L out.

    a_vis = S_rep Δα² Σ V r_rep cos θ + S_att Δα Σ edge(V) r_att cos θ,   Δα = 2π/w

edge: a lit pixel with at least one dark 4-neighbour (azimuth wraps; rows beyond the poles
do not exist). Response sets `spherical` and `planar`. Output in m/s², frame L of the
observer (rotate by Rz(ψ) into W).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core import kernels
from visswarm_fly.core.observation import as_centres, check_resolution
from visswarm_fly.jit.compiler import thread_count

# Below this many agents the parallel kernel's thread hand-off costs more than it saves, and
# on shared cores one descheduled worker stalls the whole call (docs/performance.md).
PARALLEL_MIN_AGENTS = 32


def response_code(response: str) -> int:
    """The kernels' integer code of a response set name (ValueError when unknown)."""
    try:
        return kernels.RESPONSE_CODES[response]
    except KeyError:
        raise ValueError(f"response must be 'spherical' or 'planar', got {response!r}") from None


def visual_acceleration(
    V: ArrayLike, s_rep: float = 80.0, s_att: float = 2.7, response: str = "spherical"
) -> NDArray[np.float64]:
    """a_vis (3,) in L (m/s²) of the binary image V (h, w), any resolution with h >= 2."""
    image = np.asarray(V)
    if image.ndim != 2:
        raise ValueError(f"V must be a 2-D image, got shape {image.shape}")
    h, w = check_resolution((image.shape[0], image.shape[1]))
    if image.dtype != np.bool_:
        image = image != 0
    flat = np.ascontiguousarray(image).reshape(-1).view(np.uint8)
    if flat.ctypes.data % 8:  # an offset view: copy so the uint64 words are aligned
        flat = flat.copy()
    words = flat[: 8 * (flat.shape[0] // 8)].view(np.uint64)
    a = kernels.react_image(
        flat, words, *kernels.pixel_tables(h, w), float(s_rep), float(s_att),
        response_code(response),
    )
    return np.array(a, dtype=np.float64)


def visual_accelerations_batch(
    offsets_local: NDArray[np.float64],
    starts: NDArray[np.int64],
    radius: float,
    resolution: tuple[int, int],
    s_rep: float,
    s_att: float,
    response: str,
) -> NDArray[np.float64]:
    """a_vis (N, 3) of N agents, each in ITS local frame L (m/s²), render and react fused.

    Agent i sees the neighbours offsets_local[starts[i]:starts[i+1]] (rows of (T, 3), m, in
    agent i's L, already filtered by `neighbours_in_view`). Equal to
    visual_acceleration(render_observation(those rows, radius, resolution), ...) per agent,
    without building the whole image. Runs in parallel over agents for larger N.
    """
    h, w = check_resolution(resolution)
    if not radius >= 0.0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    offsets = as_centres(offsets_local)
    bounds = np.ascontiguousarray(starts, dtype=np.int64)
    if bounds.ndim != 1 or not kernels.starts_are_valid(bounds, offsets.shape[0]):
        raise ValueError("starts must be N + 1 row offsets rising from 0 to len(offsets_local)")
    n = bounds.shape[0] - 1
    code = response_code(response)
    tables = kernels.pixel_tables(h, w)
    if n < PARALLEL_MIN_AGENTS:
        images, lits = kernels.SCRATCH.get(h, w, 1)
        kernel = kernels.accelerations_serial
    else:
        images, lits = kernels.SCRATCH.get(h, w, min(thread_count(), n))
        kernel = kernels.accelerations_parallel
    out = np.empty((n, 3))
    kernel(offsets, bounds, float(radius), *tables, float(s_rep), float(s_att), code,
           images, lits, out)
    return out
