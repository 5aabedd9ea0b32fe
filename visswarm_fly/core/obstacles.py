"""The world the agents fly in: fixed obstacles and moving outsiders (traffic), and its geometry.

Everything is in the world frame W (local ENU about the mission origin, metres; times in
seconds of mission time). Pure values and functions: no I/O, no clock.

- Obstacles: `Cylinder` (vertical, finite: a pole, a mast, a tree trunk), `Box`
  (axis-aligned: a building) and `Sphere`. `obstacle_arrays` packs them into the kernel
  layout every compiled caller takes (`ObstacleArrays`, float64, C-contiguous):
  cylinders (K, 5) `[cx, cy, radius, bottom, top]`, boxes (K, 6)
  `[min_x, min_y, min_z, max_x, max_y, max_z]`, spheres (K, 4) `[cx, cy, cz, radius]`.
- Outsiders: `Traffic`, a sphere of its own radius moving along a path of `[t, x, y, z]`
  points, linear between them. It is in the world from its first time to its last (a
  path of one point: a still outsider from that time on); before and after it is not
  (not drawn, not measured).
- Geometry: `surface_distances` gives, for each point, the signed distance (m) to each
  obstacle's surface (negative inside); `outsider_distances` the same for outsiders'
  spheres. An agent of radius R touches an obstacle or an outsider when the distance from
  its centre to the surface is <= R.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.jit.compiler import njit

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

Vec3 = tuple[float, float, float]
PathPoint = tuple[float, float, float, float]  # [t s, x, y, z m] in W


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder: axis through `center` (x, y) from z = `bottom` up to `top` (m, W)."""

    center: tuple[float, float]
    radius: float
    bottom: float
    top: float


@dataclass(frozen=True)
class Box:
    """An axis-aligned box from corner `min` to corner `max` (m, W; min <= max per axis)."""

    min: Vec3
    max: Vec3


@dataclass(frozen=True)
class Sphere:
    """A sphere about `center` (m, W)."""

    center: Vec3
    radius: float


Obstacle = Cylinder | Box | Sphere


@dataclass(frozen=True)
class Traffic:
    """An outsider: a sphere of `radius` (m) along `path` (`[t, x, y, z]`, times rising).

    `id` names it (it must not be a swarm agent's id). Present from the first time to the
    last, linear in between; a single point is still from its time on."""

    id: int
    radius: float
    path: tuple[PathPoint, ...]

    def position(self, t: float) -> Vec3 | None:
        """Where it is at mission time `t` (m, W), or None when it is not in the world."""
        path = self.path
        if not path or t < path[0][0]:
            return None
        if len(path) == 1:
            return (path[0][1], path[0][2], path[0][3])
        if t > path[-1][0]:
            return None
        for k in range(1, len(path)):
            t1 = path[k][0]
            if t <= t1:
                t0 = path[k - 1][0]
                f = (t - t0) / (t1 - t0)
                a, b = path[k - 1], path[k]
                return (a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]),
                        a[3] + f * (b[3] - a[3]))
        return None  # not reached: t <= the last time


@dataclass(frozen=True)
class World:
    """The mission's world: fixed obstacles and outsiders (`mission.world`)."""

    obstacles: tuple[Obstacle, ...] = ()
    traffic: tuple[Traffic, ...] = ()


class ObstacleArrays(NamedTuple):
    """Obstacles in the kernel layout (float64, C-contiguous; see the module docstring)."""

    cylinders: FloatArray  # (K, 5) [cx, cy, radius, bottom, top]
    boxes: FloatArray  # (K, 6) [min_x, min_y, min_z, max_x, max_y, max_z]
    spheres: FloatArray  # (K, 4) [cx, cy, cz, radius]

    @property
    def total(self) -> int:
        """How many obstacles (all kinds)."""
        return int(self.cylinders.shape[0] + self.boxes.shape[0] + self.spheres.shape[0])


def obstacle_arrays(obstacles: Sequence[Obstacle]) -> ObstacleArrays:
    """The obstacles packed by kind, in the order given within each kind."""
    cylinders = [
        (*o.center, o.radius, o.bottom, o.top) for o in obstacles if isinstance(o, Cylinder)
    ]
    boxes = [(*o.min, *o.max) for o in obstacles if isinstance(o, Box)]
    spheres = [(*o.center, o.radius) for o in obstacles if isinstance(o, Sphere)]
    return ObstacleArrays(_rows(cylinders, 5), _rows(boxes, 6), _rows(spheres, 4))


def _rows(rows: Sequence[tuple[float, ...]], width: int) -> FloatArray:
    return np.ascontiguousarray(np.array(rows, dtype=np.float64).reshape(len(rows), width))


def empty_obstacles() -> ObstacleArrays:
    """No obstacles at all."""
    return obstacle_arrays(())


# --------------------------------------------------------------------------- distances


@njit(cache=True)
def _surface_distances(
    points: FloatArray, cylinders: FloatArray, boxes: FloatArray, spheres: FloatArray,
    out: FloatArray,
) -> None:
    """out[i, k]: signed distance of points[i] to obstacle k's surface (cylinders, then
    boxes, then spheres), m; negative inside (minus the depth to the nearest face)."""
    nc = cylinders.shape[0]
    nb = boxes.shape[0]
    for i in range(points.shape[0]):
        x = points[i, 0]
        y = points[i, 1]
        z = points[i, 2]
        for k in range(nc):
            dr = math.hypot(x - cylinders[k, 0], y - cylinders[k, 1]) - cylinders[k, 2]
            dz = max(cylinders[k, 3] - z, z - cylinders[k, 4])
            out[i, k] = min(max(dr, dz), 0.0) + math.hypot(max(dr, 0.0), max(dz, 0.0))
        for k in range(nb):
            qx = max(boxes[k, 0] - x, x - boxes[k, 3])
            qy = max(boxes[k, 1] - y, y - boxes[k, 4])
            qz = max(boxes[k, 2] - z, z - boxes[k, 5])
            outside = math.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2 + max(qz, 0.0) ** 2)
            out[i, nc + k] = outside + min(max(qx, max(qy, qz)), 0.0)
        for k in range(spheres.shape[0]):
            dx = x - spheres[k, 0]
            dy = y - spheres[k, 1]
            dz = z - spheres[k, 2]
            out[i, nc + nb + k] = math.sqrt(dx * dx + dy * dy + dz * dz) - spheres[k, 3]


def surface_distances(points: ArrayLike, obstacles: ObstacleArrays) -> FloatArray:
    """(N, K) signed distances (m) from each point (N, 3) in W to each obstacle's surface,
    columns in `ObstacleArrays` order (cylinders, boxes, spheres); negative inside."""
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.empty((p.shape[0], obstacles.total))
    _surface_distances(p, obstacles.cylinders, obstacles.boxes, obstacles.spheres, out)
    return out


def outsider_distances(points: ArrayLike, centres: ArrayLike, radii: ArrayLike) -> FloatArray:
    """(N, M) distances (m) from each point (N, 3) to each outsider's sphere surface
    (centres (M, 3) in W, radii (M,)); negative inside."""
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    c = np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3)
    r = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    d = p[:, None, :] - c[None, :, :]
    return np.sqrt(np.einsum("nmk,nmk->nm", d, d)) - r[None, :]


class TrafficState(NamedTuple):
    """The outsiders in the world at one instant."""

    places: IntArray  # (M,) their places in the world's traffic list
    ids: IntArray  # (M,)
    centres: FloatArray  # (M, 3) m, W
    radii: FloatArray  # (M,) m


def traffic_at(traffic: Sequence[Traffic], t: float) -> TrafficState:
    """The outsiders present at mission time `t` (s), in the order of `traffic`."""
    index: list[int] = []
    centres: list[Vec3] = []
    for k, outsider in enumerate(traffic):
        where = outsider.position(t)
        if where is not None:
            index.append(k)
            centres.append(where)
    return TrafficState(
        np.array(index, dtype=np.int64),
        np.array([traffic[k].id for k in index], dtype=np.int64),
        np.array(centres, dtype=np.float64).reshape(len(index), 3),
        np.array([traffic[k].radius for k in index], dtype=np.float64),
    )


def contact_onsets(touching: BoolArray, before: BoolArray) -> int:
    """How many pairs start touching now: True in `touching`, False in `before` (same shape)."""
    return int(np.count_nonzero(touching & ~before))


__all__ = [
    "Box",
    "Cylinder",
    "Obstacle",
    "ObstacleArrays",
    "Sphere",
    "Traffic",
    "TrafficState",
    "World",
    "contact_onsets",
    "empty_obstacles",
    "obstacle_arrays",
    "outsider_distances",
    "surface_distances",
    "traffic_at",
]
