"""The flight record's world: how near the agents came to the mission's obstacles and to
outsiders, and how often they touched one (a mission with a `world` only).

The keys mean what the simulator's do (docs/simulator.md, "The world"); only where the
facts come from differs. Pure: the station passes in poses, statuses and host time; no
clock, no network.

- Obstacles: the agents in the air (climbing and landing ones included), each moved to one
  instant (`plan.at_one_instant`, as the station's other metrics), against the mission's
  obstacles through `core.world.WorldWatch` (the simulator's own measure): the least
  distance (m) from an agent's centre to an obstacle's surface, negative inside, and the
  contact onsets (an agent's sphere of `swarm.radius` starting to touch an obstacle).
- Outsiders: the ground station knows no truth of where an outsider is; it takes the
  agents' word. Each agent's status lists the outsiders it draws now (`Status.outsiders`:
  id, position as drawn (W, m, latency-compensated) and the distance (m) from the agent's
  centre to the outsider's sphere, as the agent measured it). `closest_outsider` is the
  least distance an agent in the air reported; a contact is a status of an agent reporting
  an outsider at a distance <= `swarm.radius` after one that did not (onsets per agent
  and outsider, as in the simulator). Counted from the mission's start (swarm on) on, as
  every row of the run directory; the first report of each outsider is logged whenever it
  comes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from visswarm_fly.core.obstacles import World, surface_distances
from visswarm_fly.core.world import WorldWatch
from visswarm_fly.fadar.messages import Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.ground import plan
from visswarm_fly.mission.interpreter import AIRBORNE_STATES
from visswarm_fly.mission.world import outsider_radius

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class OutsiderNow:
    """One outsider as the agents report it now: the report of the nearest agent."""

    id: int  # its ICAO address (the mission's `world.traffic` id)
    position: Vec3  # m, W, where that agent draws it
    distance: float  # m, from that agent's centre to the outsider's sphere (negative inside)
    agent: int  # the reporting agent
    radius: float  # m, its sphere: the mission's radius for its id, else the agent's default


def in_the_air(status: Status) -> bool:
    """Whether the agent of `status` is in the air (the simulator's measured agents)."""
    return status.in_air or status.state in AIRBORNE_STATES


def outsiders_now(
    statuses: Mapping[int, Status | None], radii: Mapping[int, float]
) -> list[OutsiderNow]:
    """Every outsider reported in `statuses` (agent id -> its latest fresh status), once,
    from the report with the least distance; nearest first (then by id). `radii`: the
    mission's outsider radii by id (m)."""
    best: dict[int, OutsiderNow] = {}
    for agent, status in sorted(statuses.items()):
        if status is None:
            continue
        for seen in status.outsiders:
            known = best.get(seen.id)
            if known is None or seen.distance < known.distance:
                position = (float(seen.position[0]), float(seen.position[1]),
                            float(seen.position[2]))
                radius = outsider_radius(seen.id, dict(radii))
                best[seen.id] = OutsiderNow(seen.id, position, float(seen.distance), agent, radius)
    return sorted(best.values(), key=lambda o: (o.distance, o.id))


class WorldRecord:
    """The world's metrics over one flight (see the module docstring).

    `ids`: the mission's agents (their rows for `WorldWatch`); `radius`: `swarm.radius` (m).
    """

    def __init__(self, world: World, ids: Sequence[int], radius: float) -> None:
        self.ids = tuple(ids)
        self._rows = {agent: k for k, agent in enumerate(self.ids)}
        self.watch = WorldWatch(world, len(self.ids), radius)  # obstacles only: no traffic set
        self.radius = radius
        self.radii = {t.id: t.radius for t in world.traffic}
        self.outsider_contacts = 0
        self.closest_outsider = math.inf
        self._touching: dict[int, frozenset[int]] = {}  # agent -> outsiders its last status touched
        self._closest: dict[int, float] = {}  # outsider id -> least reported distance (m)
        self._seen_by: dict[int, set[int]] = {}  # outsider id -> agents that reported it
        self._reported: set[int] = set()  # outsiders ever reported (the log's first line)

    def warm_up(self) -> None:
        """Load the obstacle distances' compiled kernel now, with everyone on the ground (as
        the station's metrics: compiled by the first row instead, it would stall the
        station's loop in the air). Counts nothing."""
        surface_distances(np.zeros((1, 3)), self.watch.obstacles)

    @property
    def contacts(self) -> int:
        """Contact onsets so far: obstacles (from the poses) and outsiders (reported)."""
        return self.watch.contacts + self.outsider_contacts

    def status(self, status: Status, recording: bool) -> list[str]:
        """Note one agent's status: its outsiders' distances and contacts (while
        `recording`: from the mission's start on; only an agent in the air counts). Returns
        the lines worth logging (an outsider's first report)."""
        lines = []
        for seen in status.outsiders:
            if seen.id not in self._reported:
                self._reported.add(seen.id)
                x, y, z = seen.position
                lines.append(
                    f"outsider {seen.id} first reported by agent {status.id}: at "
                    f"({x:.1f}, {y:.1f}, {z:.1f}), {seen.distance:.1f} m from it"
                )
        if not recording:
            return lines
        seen_now = status.outsiders if in_the_air(status) else ()
        touching = frozenset(o.id for o in seen_now if o.distance <= self.radius)
        self.outsider_contacts += len(touching - self._touching.get(status.id, frozenset()))
        self._touching[status.id] = touching
        for seen in seen_now:
            distance = float(seen.distance)
            if math.isfinite(distance):
                self._closest[seen.id] = min(self._closest.get(seen.id, math.inf), distance)
                self.closest_outsider = min(self.closest_outsider, distance)
            self._seen_by.setdefault(seen.id, set()).add(status.id)
        return lines

    def measure(
        self, poses: Sequence[Neighbour], wall: float, statuses: Mapping[int, Status | None]
    ) -> tuple[float, float, int]:
        """This tick's world columns of metrics.csv: (closest obstacle m, closest outsider
        m, contacts so far), nan where there is nothing to measure. `poses`: the latest
        poses of the agents in the air, moved to `wall` (unix s); the obstacle contacts
        that start now are counted. `statuses`: every agent's latest fresh status."""
        known = [p for p in poses if p.id in self._rows]
        positions = np.full((len(self.ids), 3), np.nan)
        rows = np.array([self._rows[p.id] for p in known], dtype=np.int64)
        if known:
            positions[rows] = plan.at_one_instant(known, wall)
        obstacle, _ = self.watch.measure(positions, rows)
        flying = {i: s for i, s in statuses.items() if s is not None and in_the_air(s)}
        nearest = outsiders_now(flying, self.radii)
        outsider = nearest[0].distance if nearest else math.nan
        return obstacle, outsider, self.contacts

    def summary(self) -> dict[str, object]:
        """summary.json's world keys: `closest_obstacle`, `closest_outsider` (m, the least
        over the flight; null: never measured), `contacts` (the total), and `outsiders`:
        {id: {"closest": m or null, "seen_by": [agent ids]}} of every outsider an agent in
        the air reported."""
        return {
            "closest_obstacle": self.watch.summary()["closest_obstacle"],
            "closest_outsider": _rounded(self.closest_outsider),
            "contacts": self.contacts,
            "outsiders": {
                str(i): {
                    "closest": _rounded(self._closest.get(i, math.inf)),
                    "seen_by": sorted(self._seen_by[i]),
                }
                for i in sorted(self._seen_by)
            },
        }


def _rounded(x: float) -> float | None:
    return round(x, 4) if math.isfinite(x) else None


__all__ = ["OutsiderNow", "WorldRecord", "in_the_air", "outsiders_now"]
