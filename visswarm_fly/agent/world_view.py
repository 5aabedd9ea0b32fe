"""The mission's world in one agent's picture, on board: outsiders and obstacles.

Built by the control loop only for a mission with a `world` (`world_view_of`: None
without one, and then nothing of this runs). Each swarm tick (`update` with the
snapshot; swarming means airborne):

- **Outsiders** (only when the observation has an outsider class): the snapshot's
  outsiders heard over ADS-B (`VehicleSnapshot.outsiders`) are drawn where they are now,
  `agent.outsiders.drawn_outsiders` with the horizon `STALE_AFTER` (3 s: an ADS-B report
  is routinely 0.5-1 s old, so the peers' pose horizon would drop most of them; the table
  forgets an aircraft after the same 3 s anyway), each a sphere of its `world.traffic`
  radius (`outsider_radius`, 1 m for an id the mission does not name), and handed to the
  controller (`SwarmStep.set_outsiders`) as a `TrafficState` (places: their order here).
  The outsider class's range, blind spots and noise then decide what the image shows, as
  the observation's do for peers.
- **Distances** (m) from the own position (W) to each drawn outsider's sphere surface and
  to each obstacle's surface (`core.obstacles.outsider_distances`, `surface_distances`;
  negative inside): the run's least ones (`summary`) and, per tick, the drawn outsiders
  nearest first (`seen`: the status's `outsiders`, at most `MAX_OUTSIDERS_SEEN`, those
  within the status's coordinate bound).
- **Log**: `outsider_drawn` {id, distance m, age s} the first tick an outsider is drawn
  (and again after it left), `outsider_left` {id} when it is no longer drawn; leaving
  the swarm takes every drawn outsider out of the picture.
"""

from __future__ import annotations

import math

import numpy as np

from visswarm_fly.agent.outsiders import STALE_AFTER, drawn_outsiders
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.core.obstacles import (
    TrafficState,
    obstacle_arrays,
    outsider_distances,
    surface_distances,
)
from visswarm_fly.fadar.messages import MAX_COORD, MAX_OUTSIDERS_SEEN, OutsiderSeen
from visswarm_fly.mission.schema import Mission
from visswarm_fly.mission.world import outsider_radius


class WorldView:
    """One agent's outsiders and obstacles, tick by tick (see the module)."""

    def __init__(self, mission: Mission, agent_id: int, log: RunLog) -> None:
        assert mission.world is not None
        self.log = log
        self.draws_outsiders = mission.observation_for(agent_id).outsider is not None
        self.radii = {t.id: t.radius for t in mission.world.traffic}  # id -> m
        self.obstacles = obstacle_arrays(mission.world.obstacles)
        self.closest_obstacle = math.inf  # m, least over the swarm ticks
        self.closest_outsider = math.inf  # m, least over the ticks one was drawn
        self.drawn: frozenset[int] = frozenset()  # ids in the picture now

    def update(self, swarming: bool, s: VehicleSnapshot, now: float, swarm: SwarmStep
               ) -> tuple[OutsiderSeen, ...]:
        """This tick's world (`s` the snapshot, `now` monotonic s, the outsiders' clock)
        into `swarm`'s picture while `swarming` (else nothing drawn). The drawn outsiders,
        nearest first (at most MAX_OUTSIDERS_SEEN)."""
        if not swarming or s.position is None:
            self._left(frozenset())
            return ()
        p = np.asarray(s.position, dtype=np.float64).reshape(1, 3)
        if self.obstacles.total:
            d = float(surface_distances(p, self.obstacles).min())
            self.closest_obstacle = min(self.closest_obstacle, d)
        if not self.draws_outsiders:
            return ()
        drawn = drawn_outsiders(s.outsiders, now, STALE_AFTER)
        ids = np.array(drawn.ids, dtype=np.int64)
        centres = np.ascontiguousarray(drawn.positions, dtype=np.float64).reshape(-1, 3)
        radii = np.array([outsider_radius(i, self.radii) for i in drawn.ids], dtype=np.float64)
        swarm.set_outsiders(TrafficState(np.arange(len(ids), dtype=np.int64), ids, centres, radii))
        distances = outsider_distances(p, centres, radii)[0]
        if len(distances):
            self.closest_outsider = min(self.closest_outsider, float(distances.min()))
        now_drawn = frozenset(drawn.ids)
        for k in np.argsort(distances, kind="stable").tolist():
            if drawn.ids[k] not in self.drawn:
                self.log.event("outsider_drawn", id=drawn.ids[k],
                               distance=round(float(distances[k]), 3),
                               age=round(float(drawn.ages[k]), 3))
        self._left(now_drawn)
        return _seen(drawn.ids, centres, distances)

    def _left(self, now_drawn: frozenset[int]) -> None:
        for i in sorted(self.drawn - now_drawn):
            self.log.event("outsider_left", id=i)
        self.drawn = now_drawn

    def carry(self, before: WorldView | None) -> WorldView:
        """This view with the least distances of `before` (a mission handed out anew)."""
        if before is not None:
            self.closest_obstacle = min(self.closest_obstacle, before.closest_obstacle)
            self.closest_outsider = min(self.closest_outsider, before.closest_outsider)
        return self

    def summary(self) -> dict[str, object]:
        """The run summary's keys: the least distances (m; null: never measured)."""
        return {"closest_outsider": _rounded(self.closest_outsider),
                "closest_obstacle": _rounded(self.closest_obstacle)}


def _seen(ids: tuple[int, ...], centres: np.ndarray, distances: np.ndarray
          ) -> tuple[OutsiderSeen, ...]:
    """The status's outsiders: nearest first, those within its bounds, mm resolution."""
    seen: list[OutsiderSeen] = []
    for k in np.argsort(distances, kind="stable").tolist():
        c = centres[k]
        if not (np.all(np.abs(c) <= MAX_COORD) and abs(distances[k]) <= MAX_COORD):
            continue
        x, y, z = (round(float(v), 3) for v in c)
        seen.append(OutsiderSeen(ids[k], (x, y, z), round(float(distances[k]), 3)))
        if len(seen) == MAX_OUTSIDERS_SEEN:
            break
    return tuple(seen)


def _rounded(x: float) -> float | None:
    return round(x, 4) if math.isfinite(x) else None


def world_view_of(mission: Mission, agent_id: int, log: RunLog,
                  before: WorldView | None = None) -> WorldView | None:
    """The agent's view of the mission's world (None without a `world`), keeping the
    least distances of the view `before` it."""
    if mission.world is None:
        return None
    return WorldView(mission, agent_id, log).carry(before)
