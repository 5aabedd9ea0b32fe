"""What the ground station knows about the swarm right now, from the link's latest data.

Reads only (`GroundLink` stores; this answers): fresh statuses, who is in the air, the
poses of those flying, who was ever heard from, and whether everyone is down again.
Times are the monotonic clock of the link's receive stamps.
"""

from __future__ import annotations

from visswarm_fly.fadar.messages import Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.ground import plan
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.mission.interpreter import AIRBORNE_STATES
from visswarm_fly.timebase import Clock


class SwarmView:
    def __init__(
        self, link: GroundLink, ids: tuple[int, ...], status_max_age: float, clock: Clock
    ) -> None:
        self.clock = clock
        self.link = link
        self.ids = ids
        self.status_max_age = status_max_age  # s, an older status counts as missing

    def statuses(self) -> dict[int, Status | None]:
        now = self.clock.monotonic()
        return {i: self.link.fresh_status(i, now, self.status_max_age) for i in self.ids}

    def airborne(self) -> set[int]:
        return {
            i
            for i, s in self.statuses().items()
            if s is not None and (s.in_air or s.state in AIRBORNE_STATES)
        }

    def flying_poses(self) -> list[Neighbour]:
        """The latest pose (under 1 s old) of every agent in the air."""
        now, flying = self.clock.monotonic(), self.airborne()
        poses = [self.link.poses.latest(i) for i in sorted(flying)]
        return [p for p in poses if p is not None and now - p.received < 1.0]

    def drawn_poses(self) -> list[Neighbour]:
        """The latest pose (under 1 s old) of every agent in the air that its peers draw
        (hold, goto, swarm, failsafe: not climbing, not landing), as the simulator counts
        the swarm."""
        return [p for p in self.flying_poses() if p.drawn]

    def seen(self) -> set[int]:
        """Agents heard from at all (liveliness, status or pose)."""
        link = self.link
        return {
            i
            for i in self.ids
            if i in link.alive or i in link.statuses or link.poses.latest(i) is not None
        }

    def everyone_down(self) -> bool:
        """Every agent ever seen is idle on the ground again, and disarmed (the autopilot
        disarms a few seconds after touch-down); agents never seen are not waited for."""
        statuses = self.statuses()
        landed = plan.state_problems(sorted(self.seen()), statuses, plan.DONE_STATES)
        armed = any(s is not None and s.armed for s in statuses.values())
        return not landed and not armed and not self.airborne()

    def landing_problems(self) -> list[str]:
        if self.everyone_down():
            return []
        return [
            "not everyone down",
            *plan.state_problems(sorted(self.seen()), self.statuses(), plan.DONE_STATES),
        ]
