"""Why a ground command is unsafe now: asked by step 2 of a control tick before the
lifecycle decides (`CommandIntake.handle`'s blocker).

A resume: the `safety.resume_blocker` facts (autopilot link, in the air, own position
fresh and valid, ground station heard) or a clock in doubt; swarm on: a clock in doubt;
a take-off: beyond the agent's own hard limits, or a peer in the air over our spot; a
target or goto point: beyond the mission's or the agent's bounds
(`physical.point_refusal`). Times are the host's monotonic s, positions ENU about the
mission origin (m).
"""

from __future__ import annotations

from collections.abc import Callable

from visswarm_fly.agent.clock import SwarmClock, clock_blocker
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.decisions.autopilot_link import AutopilotLink
from visswarm_fly.decisions.safety import resume_blocker, takeoff_blocker, takeoff_limit_blocker
from visswarm_fly.fadar.messages import Command
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.mission.interpreter import AIRBORNE_STATES
from visswarm_fly.mission.physical import HardLimits, point_refusal
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Goto, Resume, Swarm, Takeoff, Target


class CommandGate:
    """The blockers of the commands that could be unsafe ("" when a command is not);
    `mission()` is the mission flown now, `ground_last_heard()` the monotonic s the
    ground station was last heard."""

    def __init__(
        self,
        agent_id: int,
        mission: Callable[[], Mission],
        table: NeighbourTable,
        link: AutopilotLink,
        clock: SwarmClock,
        limits: HardLimits,
        ground_last_heard: Callable[[], float],
    ) -> None:
        self.id = agent_id
        self.mission = mission
        self.table = table
        self.link = link
        self.clock = clock
        self.limits = limits  # the agent's own bounds (--max-radius, --max-altitude)
        self.ground_last_heard = ground_last_heard

    def blocker(self, command: Command, s: VehicleSnapshot, now: float) -> str:
        """Why `command` (resume, swarm on, takeoff, a target or goto point) is unsafe now
        ("" when it is not); a point or a take-off beyond the agent's own hard limits too."""
        match command.order:
            case Resume():
                return self._resume_blocker(s, now) or self._clock_blocker()
            case Swarm(on=True):
                return self._clock_blocker()
            case Takeoff(altitude=altitude):
                return (takeoff_limit_blocker(s.position, altitude, self.limits)
                        or self._takeoff_blocker(s, now))
            case Goto(position=position) | Target(position=position) if position is not None:
                x, y, z = (float(c) for c in position)
                return point_refusal(self.mission(), command.kind, (x, y, z), self.id,
                                     self.limits)
        return ""

    def _takeoff_blocker(self, s: VehicleSnapshot, now: float) -> str:
        """A peer in the air over our spot: current peers in an airborne state (climbing
        and landing ones too) and the silent ones where they were last heard."""
        airborne = [n for n in self.table.current(now) if n.state in AIRBORNE_STATES]
        airborne += self.table.silent(now)
        return takeoff_blocker(s.position, [(n.id, n.position) for n in airborne])

    def _resume_blocker(self, s: VehicleSnapshot, now: float) -> str:
        return resume_blocker(now, self.link.up, s.in_air, s.position_stamp, s.position,
                              self.ground_last_heard(), self.mission().flight, self.limits)

    def _clock_blocker(self) -> str:
        return clock_blocker(self.clock.source, self.clock.estimate(),
                             self.mission().flight.max_clock_offset)


__all__ = ["CommandGate"]
