"""A `Replay` as the data block of the replay page: JSON with gzip'd, base64 typed arrays.

The page decodes each array with the browser's own DecompressionStream("gzip") (no
library, works from file://). Arrays (all little-endian):

- `positions`: uint16, frame-major (frame, agent, axis). Each axis is quantised as
  `lo[axis] + code * q[axis]` m with q = max(QUANTUM, span / 65534): at most q/2 = 2.5 mm
  off for a run spanning up to 327 m an axis (coarser beyond: stated in the payload).
  65535 means "not seen yet". Stored as differences from the previous frame (mod 2^16):
  a smooth path's differences are small and compress ~3x better than the codes.
- `flags`: uint8 (frame, agent): bit 0 leader, bits 1-2 the state (index into
  `timeline.STATES`), bit 3 closer than the safety distance to another agent.
- `violations`: uint32 rows (frame, a, b) of agent indices closer than the safety distance.
- `metrics`: float32 rows (t, d_min, d_avgmin, polarization, speed).

With a mission world (`Replay.world`), `world`: the obstacles as plain rows in the kernel
layout (m, W: `cylinders` [cx, cy, radius, bottom, top], `boxes` [min_x, min_y, min_z, max_x,
max_y, max_z], `spheres` [cx, cy, cz, radius]) and the outsiders (`outsider_ids`,
`outsider_radii` m, `outsiders`: float32 (frame, outsider, axis) m, W, nan where one is not
in the world). Without a world the key is left out (the page of such a run is as before).
"""

from __future__ import annotations

import base64
import gzip

import numpy as np
import numpy.typing as npt

from visswarm_fly.view import timeline
from visswarm_fly.view.replay import METRIC_NAMES, Replay

QUANTUM = 0.005  # m, the finest position step
ABSENT = 65535

FLAG_LEADER = 1
FLAG_STATE_SHIFT = 1
FLAG_VIOLATION = 8


def _packed(array: npt.NDArray[np.generic]) -> str:
    return base64.b64encode(gzip.compress(array.tobytes(), 9, mtime=0)).decode("ascii")


def quantise(
    positions: npt.NDArray[np.float64],
) -> tuple[npt.NDArray[np.uint16], list[float], list[float]]:
    """(codes, lo, q) of positions (frames, agents, 3): `lo + code * q` per axis, ABSENT
    where a position is nan."""
    lo: list[float] = []
    q: list[float] = []
    codes = np.full(positions.shape, ABSENT, dtype=np.uint16)
    for axis in range(3):
        values = positions[..., axis]
        seen = np.isfinite(values)
        low = float(values[seen].min()) if seen.any() else 0.0
        high = float(values[seen].max()) if seen.any() else 0.0
        step = max(QUANTUM, (high - low) / (ABSENT - 1))
        codes[..., axis][seen] = np.rint((values[seen] - low) / step).astype(np.uint16)
        lo.append(low)
        q.append(step)
    return codes, lo, q


def agent_flags(replay: Replay) -> npt.NDArray[np.uint8]:
    """(frames, agents) uint8: bit 0 leader, bits 1-2 the state, bit 3 too close (above)."""
    index = {agent: k for k, agent in enumerate(replay.ids)}
    flags = np.zeros((replay.frames, len(replay.ids)), dtype=np.uint8)
    for change in replay.roles:
        k = max(0, int(np.ceil((change.t - replay.t0) / replay.dt - 1e-6)))
        if change.value == "leader":
            flags[k:, index[change.agent]] |= FLAG_LEADER
        else:
            flags[k:, index[change.agent]] &= 0xFF ^ FLAG_LEADER
    state_bits = 0b110
    for change in replay.states:
        k = max(0, int(np.ceil((change.t - replay.t0) / replay.dt - 1e-6)))
        code = timeline.STATES.index(change.value) << FLAG_STATE_SHIFT
        column = flags[k:, index[change.agent]]
        flags[k:, index[change.agent]] = (column & (0xFF ^ state_bits)) | code
    v = replay.violations
    if len(v):
        flags[v[:, 0], v[:, 1]] |= FLAG_VIOLATION
        flags[v[:, 0], v[:, 2]] |= FLAG_VIOLATION
    return flags


def world_block(replay: Replay) -> dict[str, object] | None:
    """The page's `world` (see the module docstring), None without a world."""
    world = replay.world
    if world is None:
        return None
    from visswarm_fly.core.obstacles import obstacle_arrays

    arrays = obstacle_arrays(world.obstacles)
    return {
        "cylinders": arrays.cylinders.tolist(),
        "boxes": arrays.boxes.tolist(),
        "spheres": arrays.spheres.tolist(),
        "outsider_ids": [o.id for o in world.traffic],
        "outsider_radii": [o.radius for o in world.traffic],
        "outsiders": _packed(replay.outsiders.astype("<f4")),
    }


def payload(replay: Replay) -> dict[str, object]:
    """The page's data block (JSON-able)."""
    codes, lo, q = quantise(replay.positions)
    deltas = codes.copy()
    deltas[1:] = codes[1:] - codes[:-1]  # uint16: wraps mod 2^16, the page adds back
    violation_frames = np.unique(replay.violations[:, 0]).tolist()
    world = world_block(replay)
    return {
        "title": replay.title,
        "source": replay.source,
        "radius": replay.radius,
        "safety": replay.safety,
        "ids": list(replay.ids),
        "t0": replay.t0,
        "dt": replay.dt,
        "frames": replay.frames,
        "lo": lo,
        "q": q,
        "states": list(timeline.STATES),
        "steps": [{"t": s.t, "index": s.index, "label": s.label} for s in replay.steps],
        "violation_times": [replay.t0 + k * replay.dt for k in violation_frames],
        "violation_pairs": len({(int(a), int(b)) for _, a, b in replay.violations}),
        "metric_names": list(METRIC_NAMES),
        "positions": _packed(deltas),
        "flags": _packed(agent_flags(replay)),
        "violations": _packed(replay.violations.astype("<u4")),
        "metrics": _packed(replay.metrics.astype("<f4")),
        **({"world": world} if world is not None else {}),
    }


__all__ = ["ABSENT", "QUANTUM", "agent_flags", "payload", "quantise", "world_block"]
