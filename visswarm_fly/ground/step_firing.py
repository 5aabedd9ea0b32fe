"""The mission itself, from swarm on to the last step: the ground station fires the steps.

The mission start the interpreter says (swarm on for every agent) goes out and, once every
agent flies in the swarm, mission time 0: the run directory records from then on. Then,
each tick, the mission interpreter (`mission.interpreter`, the simulator's own), fed with
the centre of mass and swarm speed of the poses of the agents drawn in the observation
(hold, goto, swarm, failsafe) and the agents' states, says which steps are due; each goes
out timed and retried (`GroundLink.send_step`), except to an agent it must not send where
it would fly (`mission.physical.point_refusal`: refused here, as the agent would). After
the last step, at `sim.duration`, everyone lands.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from visswarm_fly.ground import plan
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.record import FlightRecord
from visswarm_fly.ground.station_recording import StationRecording
from visswarm_fly.ground.station_state import StationOptions, StationState, WaitFor
from visswarm_fly.ground.swarm_view import SwarmView
from visswarm_fly.mission.interpreter import MissionInterpreter, Order, Send
from visswarm_fly.mission.physical import point_refusal
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Target
from visswarm_fly.rundir.refusals import Refusal


class StepFiring:
    """Fires `interpreter`'s orders for `mission` through `link`; `orders` maps the seq of
    each command sent to the order it carried, `ground_refused` the requests this station
    refused itself (both for summary.json `refused`)."""

    def __init__(
        self,
        mission: Mission,
        link: GroundLink,
        view: SwarmView,
        state: StationState,
        options: StationOptions,
        interpreter: MissionInterpreter,
        recording: StationRecording,
        wait_for: WaitFor,
        land_all: Callable[[], None],
        show: Callable[[], None],
        say: Callable[[str], None],
    ) -> None:
        self.mission = mission
        self.link = link
        self.view = view
        self.state = state
        self.options = options
        self.interpreter = interpreter
        self.recording = recording
        self._wait_for = wait_for
        self._land_all = land_all
        self._show = show
        self._say = say
        self.orders: dict[int, Order] = {}  # seq of a command we sent -> the order it carried
        # the requests of steps this station refused itself (a target it must not send):
        # summary.json `refused` entries, as the agents' own refusals
        self.ground_refused: list[Refusal] = []

    async def switch_on(self) -> None:
        """The mission start; mission time 0 once every agent flies in the swarm."""
        ids = self.mission.agent_ids
        self._say("swarm on")
        start = self.interpreter.start()
        for send in start.sends:
            self._send(start, send)
        await self._wait_for(
            "switching the swarm on",
            lambda: plan.state_problems(ids, self.view.statuses(), frozenset({"swarm"})),
            self.options.swarm_on_timeout,
        )
        self.state.t0 = self.state.clock.monotonic()
        self.recording.open()

    async def fly(self) -> None:
        """Each tick a metrics row and the steps due, until everyone lands."""
        self.state.phase = "mission"
        period = 1.0 / self.options.tick_hz
        while not self.state.landing:
            t = self.state.mission_time()
            self.recording.sample_metrics()
            if not self.state.paused:
                com, speed = plan.swarm_state(self.view.drawn_poses())
                states = {i: s.state if s else None for i, s in self.view.statuses().items()}
                for order in self.interpreter.due(t, com, speed, states):
                    self._fire(order)
                if self.interpreter.finished and t >= self.mission.sim.duration:
                    self._say(f"mission time {t:.0f} s is over: landing everyone")
                    self._land_all()
                if self.view.everyone_down():
                    self.state.landing = True
            self._show()
            await asyncio.sleep(period)

    def refused(self, record: FlightRecord) -> list[Refusal]:
        """Every refused request of the start or a step, the agents' (in `record`) and this
        station's own, by time (the start's first), then agent."""
        orders = {seq: (o.index, o.name, o.time) for seq, o in self.orders.items()}
        return sorted(record.refusals(orders) + self.ground_refused,
                      key=lambda r: (r.t, r.step is not None, r.agent))

    def _fire(self, order: Order) -> None:
        step, t = order.step, order.time
        assert step is not None
        self._say(f"t {t:6.1f} s  step {step.index} ({order.how}): {order.name}")
        writer = self.recording.writer
        if writer is not None:
            writer.mark_step(t, step.index, order.how, step.name, action=step.action)
        for send in order.sends:
            self._send(order, send)

    def _send(self, order: Order, send: Send) -> None:
        agents = send.agents
        point = send.order.position if isinstance(send.order, Target) else None
        if point is not None:  # no agent is sent where it must not fly (it would refuse too)
            refusals = {a: point_refusal(self.mission, send.kind, point, a) for a in agents}
            for agent, reason in refusals.items():
                if reason:
                    self._say(f"agent {agent}: {reason} (not sent)")
                    self.ground_refused.append(Refusal(
                        t=round(order.time, 4), step=order.index, name=order.name,
                        agent=agent, kind=send.kind, reason=reason))
            agents = tuple(a for a in agents if not refusals[a])
            if not agents:
                return
        # timed (all agents act at the same instant) and retried until answered
        for command in self.link.send_step(send.order, agents):
            self.orders[command.seq] = order  # its refusals go into the summary's `refused`


__all__ = ["StepFiring"]
