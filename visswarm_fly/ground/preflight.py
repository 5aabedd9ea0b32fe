"""The ground station's preparation of a flight, every phase before swarm on:

1. hand out the mission (mission key, every second) until every agent is alive, reports
   a fresh status, stands idle and flies with the mission's `settings_hash`;
2. take off to `flight.takeoff_altitude`, wait until everyone holds in the air (an agent
   back on the ground with an error fails the phase at once);
3. send each agent to its `swarm.start` position and wait until all are there;

and, last, never go on with agents whose settings differ from the mission's.
"""

from __future__ import annotations

from collections.abc import Callable

from visswarm_fly.fadar.messages import Status
from visswarm_fly.ground import plan
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.station_state import PhaseFailed, StationOptions, StationState, WaitFor
from visswarm_fly.ground.swarm_view import SwarmView
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Goto, Takeoff


class Preflight:
    """Readies `mission` (its file's `text`) through `link` up to the start positions;
    `dropped` is every agent's drop counters when all were ready (summary.json
    `preflight_dropped`)."""

    def __init__(
        self,
        mission: Mission,
        text: str,
        link: GroundLink,
        view: SwarmView,
        state: StationState,
        options: StationOptions,
        wait_for: WaitFor,
        say: Callable[[str], None],
    ) -> None:
        self.mission = mission
        self.text = text
        self.link = link
        self.view = view
        self.state = state
        self.options = options
        self._wait_for = wait_for
        self._say = say
        self.dropped: dict[str, dict[str, int]] = {}

    async def run(self) -> None:
        """Every phase before swarm on; PhaseFailed when one fails."""
        o, ids = self.options, self.mission.agent_ids
        last_hand_out = [0.0]

        def hand_out() -> None:
            if self.state.clock.monotonic() - last_hand_out[0] >= 1.0:
                self.link.hand_out_mission(self.text)
                last_hand_out[0] = self.state.clock.monotonic()

        await self._wait_for(
            "waiting for the agents",
            lambda: plan.readiness_problems(self.mission, self.link.alive, self._statuses()),
            o.ready_timeout,
            every=hand_out,
        )
        self._note_drops()
        self.state.took_off = True
        self.link.send_to(Takeoff(self.mission.flight.takeoff_altitude), ids)
        await self._wait_for("taking off", self._failing_or(frozenset({"hold"})),
                             o.takeoff_timeout)
        for agent_id, start in zip(ids, self.mission.swarm.start_positions, strict=True):
            self.link.send(Goto(start), agent_id)
        await self._wait_for(
            "flying to the start positions",
            lambda: plan.start_problems(
                self.mission,
                {i: self.link.poses.latest(i) for i in ids},
                o.start_tolerance,
                o.start_speed,
            ),
            o.start_timeout,
        )
        self._check_settings()

    def _statuses(self) -> dict[int, Status | None]:
        return self.view.statuses()

    def _note_drops(self) -> None:
        """Every agent's drop counters when all are ready: all 0 on a healthy network."""
        self.dropped = {
            str(i): dict(s.dropped) for i, s in self._statuses().items() if s is not None
        }
        nonzero = {i: d for i, d in self.dropped.items() if any(d.values())}
        if nonzero:
            self._say(f"pre-flight drop counters not 0: {nonzero}")

    def _failing_or(self, wanted: frozenset[str]) -> Callable[[], list[str]]:
        """Problems until every agent is in `wanted`; an agent back on the ground fails at once."""

        def problems() -> list[str]:
            statuses = self._statuses()
            for agent_id, status in statuses.items():
                if status is not None and status.state == "idle" and status.last_error:
                    raise PhaseFailed(f"agent {agent_id} stayed on the ground: {status.last_error}")
            return plan.state_problems(self.mission.agent_ids, statuses, wanted)

        return problems

    def _check_settings(self) -> None:
        """Never switch on a swarm whose agents fly different settings."""
        disagree = [
            f"agent {i}: settings {s.settings_hash} != mission {self.mission.settings_hash(i)}"
            for i, s in self._statuses().items()
            if s is not None and s.settings_hash != self.mission.settings_hash(i)
        ]
        if disagree:
            raise PhaseFailed("agents disagree on the settings: " + "; ".join(disagree))


__all__ = ["Preflight"]
