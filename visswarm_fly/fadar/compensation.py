"""Latency compensation: every neighbour drawn where it is now, not where its pose was taken.

A shared pose is `age` seconds old when it is drawn: age = now − stamp, `now` the drawing
agent's synchronised clock and `stamp` the sender's (both unix s, `agent.clock`). With
compensation on, the neighbour is drawn at position + velocity × age (local ENU, m and
m/s; `observation.fadar.extrapolate: velocity`, the default) or at position + velocity ×
age + ½ acceleration × age² (m/s²; `extrapolate: acceleration`), and a pose older than
the horizon is not drawn at all (the neighbour is dropped, as the
stale rule of the neighbour table drops old poses). A stamp from the future (the two clocks
disagree by more than the pose's age) counts as age 0: drawn where it was shared. With
compensation off the shared positions are drawn as they came, whatever their age (the
receive timeout of the table still forgets silent peers).

The acceleration is not in the pose: the receiver estimates it from the velocities of
the peer's last two poses over their stamps (`acceleration`; the table keeps the previous
one's velocity and stamp with each peer), clamped to a norm (the mission's
`flight.max_accel`). Why: after a stall of the link a pose is 0.3-0.6 s old and
its velocity with it; the first-order term alone left a swarm holding behind a 250 ms
lossy link oscillating 1.2-1.8× as much as on a clean one, the second-order one about as
much as on the clean one (docs/performance.md, "Impaired links, flown").

Pure: no clocks, no I/O. The onboard agent (`agent.control_loop`) and the simulator's
model of the shared positions (`sim.shared_positions`) call the same `compensate`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.fadar.neighbour_table import Neighbour

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Compensated:
    """Where to draw M shared poses: `positions` (M, 3) ENU m, `kept` (M,) whether drawn at
    all, `ages` (M,) s (≥ 0) since each was taken."""

    positions: FloatArray
    kept: BoolArray
    ages: FloatArray


ACCELERATION_WINDOW = 0.5  # s: two poses further apart than this give no acceleration


def acceleration(
    previous_velocities: ArrayLike,
    previous_stamps: ArrayLike,
    velocities: ArrayLike,
    stamps: ArrayLike,
    limit: float,
) -> FloatArray:
    """Each peer's acceleration (M, 3) m/s², from the velocities (M, 3) m/s of its previous
    and its newest pose and their stamps (M,) s: their difference over the time between
    the stamps, its norm clamped to `limit` m/s²; zero where the two stamps are not 0 to
    ACCELERATION_WINDOW s apart (no previous pose, a gap, a clock step)."""
    v0 = np.asarray(previous_velocities, dtype=np.float64).reshape(-1, 3)
    v1 = np.asarray(velocities, dtype=np.float64).reshape(-1, 3)
    dt = (np.asarray(stamps, dtype=np.float64).reshape(-1)
          - np.asarray(previous_stamps, dtype=np.float64).reshape(-1))
    usable = (dt > 1e-3) & (dt <= ACCELERATION_WINDOW)
    a = np.where(usable[:, None], (v1 - v0) / np.where(usable, dt, 1.0)[:, None], 0.0)
    norm = np.linalg.norm(a, axis=1)
    scale = np.where(norm > limit, limit / np.maximum(norm, 1e-12), 1.0)
    return np.asarray(a * scale[:, None], dtype=np.float64)


def compensate(
    positions: ArrayLike,
    velocities: ArrayLike,
    stamps: ArrayLike,
    now: float,
    horizon: float,
    on: bool = True,
    accelerations: ArrayLike | None = None,
) -> Compensated:
    """Positions (M, 3) m and velocities (M, 3) m/s shared at `stamps` (M,) s, drawn at `now` s.

    On: each moved by velocity × age (and ½ `accelerations` (M, 3) m/s² × age² when given)
    and kept only when age ≤ `horizon` s. Off: as shared, all kept. `positions` of dropped
    rows are the shared ones (never drawn anyway).
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 3)
    ages = np.maximum(now - np.asarray(stamps, dtype=np.float64).reshape(-1), 0.0)
    if not on:
        return Compensated(p.copy(), np.ones(len(p), dtype=bool), ages)
    kept = ages <= horizon
    age = np.where(kept, ages, 0.0)[:, None]
    moved = p + v * age
    if accelerations is not None:
        moved += 0.5 * np.asarray(accelerations, dtype=np.float64).reshape(-1, 3) * age**2
    return Compensated(moved, kept, ages)


@dataclass(frozen=True)
class DrawnNeighbours:
    """What the controller draws this tick: `ids`, `positions` (K, 3) ENU m (compensated),
    `ages` (K,) s of their poses; `beyond` the ids left out for being older than the horizon;
    `silent` the ids drawn where they were last heard (`NeighbourTable.silent`, after the
    heard ones in `ids`; their poses' ages are not in `ages`)."""

    ids: tuple[int, ...]
    positions: FloatArray
    ages: FloatArray
    beyond: tuple[int, ...]
    silent: tuple[int, ...] = ()


def draw_neighbours(
    neighbours: Sequence[Neighbour],
    now: float,
    horizon: float,
    on: bool = True,
    silent: Sequence[Neighbour] = (),
    second_order: bool = False,
    acceleration_limit: float = 3.0,
) -> DrawnNeighbours:
    """The table's drawn peers (`NeighbourTable.drawn`) as the controller sees them at `now`
    (synchronised unix s), then the `silent` ones (`NeighbourTable.silent`) as they were
    last heard: not moved, whatever their age (their autopilots hold them there).
    `second_order`: extrapolate with each peer's acceleration too, estimated from its last
    two poses and clamped to `acceleration_limit` m/s²."""
    if not (second_order and neighbours):
        return _draw_first_order(neighbours, now, horizon, on, silent)
    velocities = [n.velocity for n in neighbours]
    stamps = [n.stamp for n in neighbours]
    accelerations = None
    if second_order and neighbours:
        accelerations = acceleration([n.previous_velocity for n in neighbours],
                                     [n.previous_stamp for n in neighbours],
                                     velocities, stamps, acceleration_limit)
    c = compensate(
        [n.position for n in neighbours],
        velocities,
        stamps,
        now,
        horizon,
        on,
        accelerations,
    )
    ids = [n.id for n in neighbours]
    still = np.array([n.position for n in silent], dtype=np.float64).reshape(len(silent), 3)
    return DrawnNeighbours(
        ids=tuple(i for i, k in zip(ids, c.kept, strict=True) if k) + tuple(n.id for n in silent),
        positions=np.concatenate([c.positions[c.kept], still]),
        ages=c.ages[c.kept],
        beyond=tuple(i for i, k in zip(ids, c.kept, strict=True) if not k),
        silent=tuple(n.id for n in silent),
    )


def _draw_first_order(
    neighbours: Sequence[Neighbour],
    now: float,
    horizon: float,
    on: bool,
    silent: Sequence[Neighbour],
) -> DrawnNeighbours:
    """`draw_neighbours` without accelerations, one peer at a time: `compensate`'s
    element-wise operations (age = max(now − stamp, 0); kept when age ≤ horizon; position
    + velocity × age) on each peer's floats, so the same results to the bit, without the
    arrays of a few rows (the 30 Hz tick of every agent)."""
    ids: list[int] = []
    rows: list[tuple[float, float, float]] = []
    ages: list[float] = []
    beyond: list[int] = []
    for n in neighbours:
        age = now - n.stamp
        if age < 0.0:  # max(age, 0.0)
            age = 0.0
        if not on:
            rows.append(n.position)
        elif age <= horizon:
            (x, y, z), (vx, vy, vz) = n.position, n.velocity
            rows.append((x + vx * age, y + vy * age, z + vz * age))
        else:
            beyond.append(n.id)
            continue
        ids.append(n.id)
        ages.append(age)
    rows += [n.position for n in silent]
    return DrawnNeighbours(
        ids=(*ids, *(n.id for n in silent)),
        positions=np.array(rows, dtype=np.float64).reshape(len(rows), 3),
        ages=np.array(ages, dtype=np.float64),
        beyond=tuple(beyond),
        silent=tuple(n.id for n in silent),
    )


class BeyondHorizon:
    """Counts each pose left out for its age once (it is left out on every tick until a
    newer one arrives): `seen(id, seq)` is True the first time that pose is left out."""

    def __init__(self) -> None:
        self._last: dict[int, int] = {}

    def seen(self, agent_id: int, seq: int) -> bool:
        if self._last.get(agent_id) == seq:
            return False
        self._last[agent_id] = seq
        return True
