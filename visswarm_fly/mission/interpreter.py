"""The mission interpreter: what a mission asks of which agent, and when. One semantics for
the simulator and the ground station (docs/simulator.md, "One mission interpreter").

Pure: no clock, no network. The caller (`sim.runner`, or `ground.station` with the real
poses and statuses) feeds the mission time, the swarm's centre of mass and speed over the
agents drawn in the observation (`DRAWN_STATES`: hold, goto, swarm, failsafe) and each
agent's observed lifecycle state; the interpreter answers with `Order`s: a step that fires
(or the mission start), and the requests it sends (`Send`: one `visswarm_fly.orders`
order for some agents). Every agent decides on each request with its own
`decisions.lifecycle.Lifecycle`, in flight on board and in the simulator alike, so a
request the lifecycle refuses is refused in both, with the same reason.

- The start (`start()`, mission time 0): `swarm on` for every mission agent. The agents
  are in the air at their `swarm.start` positions (in flight the ground station took them
  off and sent them there before; the simulator starts there). The start rule: swarm on
  gives no agent a target, so an agent that no step gives one is a follower, held to the
  swarm by the visual controller alone. A mission that wants agents to hold their places
  says so with a step `target: {agents: ..., position: here}` (at 0 s: from the start).
- The steps (`due()`): the triggers of `mission.triggers.StepSequencer`; each fired step's
  action becomes requests by `sends_for`. A `takeoff` reaches only agents on the ground.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy.typing as npt

from visswarm_fly import orders
from visswarm_fly.mission.schema import (
    Action,
    LandAction,
    Mission,
    ReleaseAction,
    SpeedAction,
    Step,
    SwarmAction,
    TakeoffAction,
    TargetAction,
)
from visswarm_fly.mission.triggers import StepSequencer

__all__ = ["AIRBORNE_STATES", "START_NAME", "MissionInterpreter", "Order", "Send", "sends_for"]

# Lifecycle states in the air (`decisions.lifecycle.State` values, as statuses carry them).
AIRBORNE_STATES = frozenset({"taking_off", "hold", "goto", "swarm", "failsafe", "landing"})
START_NAME = "swarm on (mission start)"  # the name of the start in records and refusals


@dataclass(frozen=True)
class Send:
    """One request, `order` (`visswarm_fly.orders`: a takeoff, target, direction, release,
    speed, swarm or land order, with its fields and units), for `agents`."""

    order: orders.Order
    agents: tuple[int, ...]

    @property
    def kind(self) -> orders.CommandKind:
        return self.order.kind


@dataclass(frozen=True)
class Order:
    """What the interpreter says at mission time `time` (s): `step` fired (None: the start)
    `how` (at/after/condition/timeout, "start"), and the requests it sends."""

    step: Step | None
    time: float
    how: str
    sends: tuple[Send, ...]

    @property
    def index(self) -> int | None:
        """The step's index in the mission (None: the start)."""
        return None if self.step is None else self.step.index

    @property
    def name(self) -> str:
        if self.step is None:
            return START_NAME
        return self.step.name or type(self.step.action).__name__


def sends_for(action: Action, states: Mapping[int, str | None]) -> list[Send]:
    """The requests one mission step sends, given each agent's observed lifecycle state
    (None or missing: unknown).

    A `takeoff` only reaches agents not in the air (the swarm is in the air at mission time
    0, as `start` positions are after take-off): in a mission that starts in the air it
    reaches no one.
    """
    agents = action.agents
    if isinstance(action, TargetAction):
        if action.here:
            return [Send(orders.Target(here=True), agents)]
        if action.position is not None:
            p = action.position
            return [Send(orders.Target((p[0], p[1], p[2])), agents)]
        d = action.direction or (1, 0, 0)
        return [Send(orders.Direction((d[0], d[1], d[2])), agents)]
    if isinstance(action, ReleaseAction):
        return [Send(orders.Release(), agents)]
    if isinstance(action, SpeedAction):
        return [Send(orders.Speed(action.on, action.target), agents)]
    if isinstance(action, SwarmAction):
        return [Send(orders.Swarm(action.on), agents)]
    if isinstance(action, TakeoffAction):
        grounded = tuple(a for a in agents if states.get(a) not in AIRBORNE_STATES)
        return [Send(orders.Takeoff(action.altitude), grounded)] if grounded else []
    assert isinstance(action, LandAction)
    return [Send(orders.Land(), agents)]


class MissionInterpreter:
    """One mission's start and steps, in order; see the module docstring."""

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.sequencer = StepSequencer(mission.steps)
        self.started = False

    @property
    def finished(self) -> bool:
        """Every step has fired."""
        return self.sequencer.finished

    @property
    def next_index(self) -> int:
        """The index of the next step to fire (== the number of steps fired)."""
        return self.sequencer.next_index

    def start(self) -> Order:
        """The mission start (mission time 0): swarm on for every mission agent, each a
        follower until a step gives it a target (the start rule)."""
        self.started = True
        agents = tuple(self.mission.agent_ids)
        return Order(None, 0.0, "start", (Send(orders.Swarm(True), agents),))

    def due(
        self,
        t: float,
        com: npt.ArrayLike | None,
        swarm_speed: float | None,
        states: Mapping[int, str | None],
    ) -> list[Order]:
        """The steps that fire at mission time `t` (s) and what they send.

        `com` (m, local ENU) and `swarm_speed` (m/s): over the drawn agents (None: none);
        `states`: each agent's observed lifecycle state."""
        return [
            Order(f.step, f.time, f.how, tuple(sends_for(f.step.action, states)))
            for f in self.sequencer.due(t, com, swarm_speed)
        ]
