"""The simulator's agents: one `decisions.lifecycle.Lifecycle` each (the onboard agent's own,
pure), and the motion mode its effects put each agent in.

The interpreter's requests (`mission.interpreter.Send`) go through each agent's
`Lifecycle.request`; a refusal is recorded (`Refusal`, summary.json `refused`) with the
lifecycle's reason, exactly as an onboard agent refuses it in flight. Accepted effects map
onto the simulator:

    SwarmOn          -> SWARM: the swarm controller flies it, with no target (a follower)
                        (resume: the target, direction or follower role stay)
    SwarmOff, Hold   -> HOVER: braking to a hover in place (still drawn by its peers)
    Goto             -> GOTO: a bounded velocity-tracking flight to the position
    SetTarget, TargetHere, SetDirection, Release, SetSpeed -> the SwarmController calls
                        (`Control`; TargetHere: target := each one's position)
    Takeoff          -> CLIMB to the altitude; arrived: `on_airborne()` -> HOVER (hold)
    Land             -> DESCEND; on the ground: `on_landed()` -> GROUND (idle)

Drawn in the observation, counted in the metrics and in the step conditions: HOVER, GOTO
and SWARM, the lifecycle states hold, goto and swarm (`fadar.messages.DRAWN_STATES`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from visswarm_fly import orders
from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.decisions import effects as ef
from visswarm_fly.decisions import lifecycle as lc
from visswarm_fly.decisions.effects import dispatch
from visswarm_fly.decisions.safety import takeoff_blocker
from visswarm_fly.mission.interpreter import Order
from visswarm_fly.mission.physical import point_refusal
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rundir.refusals import Refusal

GROUND, CLIMB, HOVER, GOTO, SWARM, DESCEND = 0, 1, 2, 3, 4, 5  # motion modes

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class Control:
    """One SwarmController call for the agents `index` (0-based): `effect` is a SetTarget,
    TargetHere (target := each one's position), SetDirection, Release or SetSpeed, or a
    SwarmOn (no target: followers)."""

    effect: lc.Effect
    index: IntArray


def _point(order: orders.Order) -> orders.Vec3 | None:
    """Where a goto or a target order flies (m, local ENU, as floats: as the lifecycle's
    effects carry it); None for the other orders and a `target here`."""
    if isinstance(order, orders.Goto | orders.Target) and order.position is not None:
        return ef.coordinates(order.position)
    return None


class SimAgents:
    """The lifecycles and motion modes of the simulator's agents (index k: agent ids[k])."""

    def __init__(self, ids: Sequence[int], mission: Mission | None = None) -> None:
        n = len(ids)
        self.mission = mission  # where targets may go (`physical.point_refusal`); None: anywhere
        self.ids = tuple(int(i) for i in ids)
        self._index = {agent_id: k for k, agent_id in enumerate(self.ids)}
        # The start: in the air at the start positions, in hold (where flight's prelude ends).
        self.lives = [lc.Lifecycle(lc.State.HOLD) for _ in range(n)]
        self.mode = np.full(n, HOVER, dtype=np.int8)
        self.climb_to = np.zeros(n)  # m, the altitude of a climb
        self.goto_to = np.zeros((n, 3))  # m, local ENU, the position of a goto
        self.refused: list[Refusal] = []

    def states(self) -> dict[int, str]:
        """Each agent's lifecycle state (the interpreter's observed states)."""
        return {
            agent_id: str(life.state) for agent_id, life in zip(self.ids, self.lives, strict=True)
        }

    def carry_out(self, order: Order, positions: FloatArray) -> list[Control]:
        """Every request of `order` through the agents' lifecycles; the motion modes change
        here, the controller calls come back (grouped: one per distinct effect). `positions`
        (N, 3) m ENU: where each agent's peers see it (a takeoff's clearance, as on board)."""
        calls: dict[lc.Effect, list[int]] = {}
        for send in order.sends:
            request = lc.Request(send.order)  # as on board (`agent.command_intake`)
            point = _point(send.order)
            for agent_id in send.agents:
                k = self._index[agent_id]
                asked = request
                if isinstance(send.order, orders.Takeoff):
                    asked = replace(request, unsafe=self._takeoff_blocker(k, positions))
                elif point is not None and self.mission is not None:
                    unsafe = point_refusal(self.mission, send.kind, point, agent_id)
                    asked = replace(request, unsafe=unsafe)
                decision = self.lives[k].request(asked)
                if not decision.accepted:
                    self.refused.append(Refusal(order.time, order.index, order.name,
                                                agent_id, send.kind, decision.reason))
                    continue
                for effect in decision.effects:
                    if self._move(k, effect):
                        calls.setdefault(effect, []).append(k)
        return [Control(e, np.sort(np.array(ks, dtype=np.int64))) for e, ks in calls.items()]

    def _takeoff_blocker(self, k: int, positions: FloatArray) -> str:
        """`decisions.safety.takeoff_blocker` for agent index `k`: its peers in the air."""
        airborne = [(self.ids[j], positions[j]) for j in np.flatnonzero(self.mode != GROUND)
                    if j != k]
        return takeoff_blocker(positions[k], airborne)

    def _move(self, k: int, effect: lc.Effect) -> bool:
        """The motion part of one effect; True when the controller has a part too."""
        return dispatch(effect, _Motion(self, k))

    def arrived(self, climbed: npt.NDArray[np.bool_], landed: npt.NDArray[np.bool_]) -> None:
        """Climbs that reached their altitude hold; descents on the ground are idle."""
        for k in np.flatnonzero(climbed):
            self.lives[k].on_airborne()
            self.mode[k] = HOVER
        for k in np.flatnonzero(landed):
            self.lives[k].on_landed()
            self.mode[k] = GROUND


class _Motion:
    """`SimAgents._move`'s handler for agent index `k`: its motion mode (and a goto's or a
    climb's end); True when the swarm controller has a part of the effect too."""

    def __init__(self, agents: SimAgents, k: int) -> None:
        self.agents = agents
        self.k = k

    def swarm_on(self, effect: ef.SwarmOn) -> bool:
        self.agents.mode[self.k] = SWARM
        return not effect.resume  # the start rule: the controller starts without a target

    def _hover(self) -> bool:
        self.agents.mode[self.k] = HOVER
        return False

    def swarm_off(self, effect: ef.SwarmOff) -> bool:
        return self._hover()

    def hold(self, effect: ef.Hold) -> bool:
        return self._hover()

    def stop_commanding(self, effect: ef.StopCommanding) -> bool:
        return self._hover()

    def goto(self, effect: ef.Goto) -> bool:
        self.agents.mode[self.k] = GOTO
        self.agents.goto_to[self.k] = effect.position
        return False

    def takeoff(self, effect: ef.Takeoff) -> bool:
        self.agents.mode[self.k] = CLIMB
        self.agents.climb_to[self.k] = effect.altitude
        return False

    def land(self, effect: ef.Land) -> bool:
        self.agents.mode[self.k] = DESCEND
        return False

    def set_target(self, effect: ef.SetTarget) -> bool:
        return True

    def target_here(self, effect: ef.TargetHere) -> bool:
        return True

    def set_direction(self, effect: ef.SetDirection) -> bool:
        return True

    def release(self, effect: ef.Release) -> bool:
        return True

    def set_speed(self, effect: ef.SetSpeed) -> bool:
        return True


class ControllerPart:
    """`sim.runner.Simulation._control`'s handler for one group's `selection` (rows of its
    controller; `mine`: the same agents' rows of `positions`, m, W): the swarm controller's
    part of an effect. The vehicle's part is the motion's (`_Motion`); here it is nothing."""

    def __init__(self, swarm: SwarmController, selection: IntArray, positions: FloatArray,
                 mine: IntArray) -> None:
        self.swarm = swarm
        self.selection = selection
        self.positions = positions
        self.mine = mine

    def swarm_on(self, effect: ef.SwarmOn) -> None:
        self.swarm.release(self.selection)  # the start rule: no target, a follower

    def target_here(self, effect: ef.TargetHere) -> None:
        self.swarm.set_target(self.selection, self.positions[self.mine])  # where each one is

    def set_target(self, effect: ef.SetTarget) -> None:
        self.swarm.set_target(self.selection, effect.position)

    def set_direction(self, effect: ef.SetDirection) -> None:
        self.swarm.set_direction(self.selection, effect.direction)

    def release(self, effect: ef.Release) -> None:
        self.swarm.release(self.selection)

    def set_speed(self, effect: ef.SetSpeed) -> None:
        self.swarm.set_speed(self.selection, effect.on, effect.target)

    def swarm_off(self, effect: ef.SwarmOff) -> None:
        pass

    def takeoff(self, effect: ef.Takeoff) -> None:
        pass

    def hold(self, effect: ef.Hold) -> None:
        pass

    def land(self, effect: ef.Land) -> None:
        pass

    def goto(self, effect: ef.Goto) -> None:
        pass

    def stop_commanding(self, effect: ef.StopCommanding) -> None:
        pass
