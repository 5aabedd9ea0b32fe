"""Latency compensation: every neighbour drawn where it is now, not where its pose was taken.

A shared pose is `age` seconds old when it is drawn: age = now − stamp, `now` the drawing
agent's synchronised clock and `stamp` the sender's (both unix s, `agent.clock`). With
compensation on, the neighbour is drawn at position + velocity × age (local ENU, m and m/s),
and a pose older than the horizon is not drawn at all (the neighbour is dropped, as the
stale rule of the neighbour table drops old poses). A stamp from the future (the two clocks
disagree by more than the pose's age) counts as age 0: drawn where it was shared. With
compensation off the shared positions are drawn as they came, whatever their age (the
receive timeout of the table still forgets silent peers).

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


def compensate(
    positions: ArrayLike,
    velocities: ArrayLike,
    stamps: ArrayLike,
    now: float,
    horizon: float,
    on: bool = True,
) -> Compensated:
    """Positions (M, 3) m and velocities (M, 3) m/s shared at `stamps` (M,) s, drawn at `now` s.

    On: each moved by velocity × age and kept only when age ≤ `horizon` s. Off: as shared,
    all kept. `positions` of dropped rows are the shared ones (never drawn anyway).
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 3)
    ages = np.maximum(now - np.asarray(stamps, dtype=np.float64).reshape(-1), 0.0)
    if not on:
        return Compensated(p.copy(), np.ones(len(p), dtype=bool), ages)
    kept = ages <= horizon
    moved = p + v * np.where(kept, ages, 0.0)[:, None]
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
) -> DrawnNeighbours:
    """The table's drawn peers (`NeighbourTable.drawn`) as the controller sees them at `now`
    (synchronised unix s), then the `silent` ones (`NeighbourTable.silent`) as they were
    last heard: not moved, whatever their age (their autopilots hold them there)."""
    c = compensate(
        [n.position for n in neighbours],
        [n.velocity for n in neighbours],
        [n.stamp for n in neighbours],
        now,
        horizon,
        on,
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
