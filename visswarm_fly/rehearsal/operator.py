"""What an operator does during a rehearsal: actions at mission times, on a node of its own.

An `Action` is awaited on the `operator` node at its mission time (s after swarm on), with
the rehearsal in hand: an operator's one-shot command (`operator_command`: the same code as
`visswarm-fly mission resume K` and its siblings, `ground.one_shot.carry_out`, on its own
bus session, sealed with the ground station's key by a process of its own in a secured
rehearsal), or a probe of a test's. Every one-shot command's answer goes to
`out_dir/operator.log` and `Operator.answers`.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from visswarm_fly.fadar.codec import PLAIN
from visswarm_fly.ground.one_shot import carry_out, one_shot_order
from visswarm_fly.rehearsal.stage import Answered, Stage

if TYPE_CHECKING:
    from visswarm_fly.ground.station import MissionStation
    from visswarm_fly.rehearsal.bus import BusSession


@dataclass(frozen=True)
class Action:
    """`run(rehearsal)` awaited at mission time `at` s on the operator's node."""

    at: float
    run: Callable[[Stage], Awaitable[None]]
    name: str = "action"


def operator_command(at: float, kind: str, agents: tuple[int, ...] = (),
                     wait: float = 5.0) -> Action:
    """`visswarm-fly mission KIND [K] --wait WAIT` at mission time `at` (every agent when
    `agents` is empty)."""

    async def run(rehearsal: Stage) -> None:
        operator = rehearsal.operator
        t = operator.mission_time()
        codec = rehearsal.codecs.get("operator", PLAIN)
        answer = await carry_out(operator.session(), rehearsal.swarm, one_shot_order(kind),
                                 agents, wait, codec, clock=rehearsal.world.clock)
        operator.record(Answered(t, kind, agents, answer))

    return Action(at, run, f"mission {kind} {','.join(map(str, agents)) or 'all'}")


class Operator:
    """Runs a rehearsal's actions at their mission times; keeps what the commands got."""

    def __init__(self, rehearsal: Stage) -> None:
        self.rehearsal = rehearsal
        self.loop = rehearsal.world.node("operator")
        self.answers: list[Answered] = []
        self._session: BusSession | None = None
        self._station: MissionStation | None = None

    def session(self) -> BusSession:
        """The operator's own session on the bus (opened at its first use)."""
        if self._session is None:
            self._session = self.rehearsal.bus.session("operator", self.loop)
        return self._session

    def mission_time(self) -> float:
        t0 = None if self._station is None else self._station.t0
        return round(self.rehearsal.world.now - (t0 or 0.0), 3)

    def record(self, answered: Answered) -> None:
        self.answers.append(answered)
        who = ",".join(map(str, answered.agents)) or "all"
        lines = [f"{answered.t:8.3f}  mission {answered.kind} {who}",
                 *(f"          {line}" for line in answered.answer.lines),
                 *([f"          {answered.answer.nobody}"] if answered.answer.nobody else [])]
        with (self.rehearsal.out_dir / "operator.log").open("a", encoding="utf-8") as log:
            log.write("\n".join(lines) + "\n")

    def schedule(self, station: MissionStation, actions: tuple[Action, ...]) -> None:
        self._station = station
        for action in sorted(actions, key=lambda a: a.at):
            self.loop.create_task(self._run(action, station), name=action.name)

    async def _run(self, action: Action, station: MissionStation) -> None:
        clock = self.rehearsal.world.clock
        while station.t0 is None:  # mission time starts at swarm on
            await asyncio.sleep(0.05)
        await asyncio.sleep(max(0.0, station.t0 + action.at - clock.monotonic()))
        await action.run(self.rehearsal)

    def close(self) -> None:
        if self._session is not None:
            self._session.close()
