"""The agent tests' parts on virtual time: vehicle models, onboard agents and a test ground.

`VirtualSwarm` is what tests/agent/harness.py's real parts are (a SITL fleet, agent
processes, a `GroundLink`), in one process on a rehearsal's `World`: each agent is the
onboard agent's own code (`Agent.run_node`) on its own node loop, its autopilot the SITL
stub's vehicle model (`ModelVehicle`) at the shipped parameters, its watchdog on its loop;
the ground is a node of the test's on the in-memory bus. `VirtualSwarm.ground` offers the
same calls as the real `GroundLink` (`send`, `command`, `wait_for`, `status`, `silence`,
`hand_out`, `put_raw`, `history`), so harness.py's `take_off`, `swarm_on` and `land`
drive either; a wait runs the world until its condition holds or its (virtual) timeout
passes, and raises then, as the real one does on the wall clock.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import numpy as np

from visswarm_fly.agent.agent import Agent
from visswarm_fly.agent.autopilot_port import AutopilotPort
from visswarm_fly.agent.heap import keep_heap
from visswarm_fly.agent.options import AgentOptions, AgentPorts
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import (
    Command,
    MessageError,
    Status,
    encode_command,
    mission_text_hash,
)
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import order_of
from visswarm_fly.rehearsal.bus import Bus, Sample
from visswarm_fly.rehearsal.loop_watchdog import LoopWatchdog
from visswarm_fly.rehearsal.model_vehicle import FleetModel, ModelVehicle
from visswarm_fly.rehearsal.runner import STUB_LAG_S
from visswarm_fly.rehearsal.virtual_loop import NodeLoop, World
from visswarm_fly.sitl.flight import FlightModel
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.timebase import inline

SWARM = "agenttest"
HOME_SPACING = 6.0  # m east between the vehicles' homes, as the SITL fleet's


class VirtualGround:
    """The test's stand-in for the ground station on the bus (see the module docstring)."""

    def __init__(self, swarm: VirtualSwarm, heartbeat: bool = True) -> None:
        self.world = swarm.world
        self.loop = swarm.world.node("ground")
        self.session = swarm.bus.session("ground", self.loop)
        self.statuses: dict[int, Status] = {}
        self.history: dict[int, list[Status]] = {}
        self.seq = 1000
        self.heartbeat_on = heartbeat
        self.last_heartbeat = self.world.now
        self.session.declare_subscriber(keys.status_all(SWARM), self._on_status)
        self.loop.create_task(self._heartbeat(), name="heartbeat")

    def _on_status(self, sample: Sample) -> None:
        try:
            status = decode_status(sample.payload.to_bytes())
        except MessageError:
            return
        self.statuses[status.id] = status
        self.history.setdefault(status.id, []).append(status)

    async def _heartbeat(self) -> None:
        while True:
            await asyncio.sleep(0.5)
            if self.heartbeat_on:
                self.send("all", "heartbeat")
                self.last_heartbeat = self.world.now

    def silence(self) -> float:
        """Stop the heartbeat; when the last one was sent (world s)."""
        self.heartbeat_on = False
        return self.last_heartbeat

    def send(self, target: int | str, kind: str, **fields: Any) -> int:
        return self.send_on(keys.cmd_key(SWARM, target), target, kind, **fields)

    def hand_out(self, text: str) -> None:
        """The ground station's mission hand-out on the mission key."""
        self.send_on(keys.mission_key(SWARM), "all", "mission", mission_yaml=text,
                     mission_hash=mission_text_hash(text))

    def send_on(self, key: str, target: int | str, kind: str, at: float | None = None,
                **fields: Any) -> int:
        self.seq += 1
        command = Command(seq=self.seq, stamp=self.world.clock.time(), sender="test",
                          target=cast(Any, target), order=order_of(kind, **fields), at=at)
        self.session.put(key, encode_command(command))
        return self.seq

    def put_raw(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload)

    def status(self, agent_id: int) -> Status | None:
        return self.statuses.get(agent_id)

    def wait_for(self, agent_id: int, predicate: Callable[[Status], bool], timeout: float,
                 what: str = "") -> Status:
        """Run the world until agent `agent_id`'s latest status satisfies `predicate`
        (AssertionError after `timeout` virtual s)."""

        def met() -> bool:
            last = self.status(agent_id)
            return last is not None and predicate(last)

        end = self.world.now + timeout
        self.world.run(until=end, done=met)
        last = self.status(agent_id)
        if last is None or not predicate(last):
            raise AssertionError(f"agent {agent_id}: timed out waiting for {what}; "
                                 f"last status {last}")
        return last

    def command(self, target: int, kind: str, timeout: float = 10.0, **fields: Any) -> Status:
        """Send a command to one agent and wait for its acknowledgement (accepted or not)."""
        seq = self.send(target, kind, **fields)
        return self.wait_for(target, lambda s: s.ack is not None and s.ack.seq == seq, timeout,
                             f"ack of {kind}")


class VirtualAgent:
    """One agent's node: its loop, its agent and its vehicle link (once connected)."""

    def __init__(self, swarm: VirtualSwarm, agent_id: int, mission_path: Path | None,
                 log_dir: Path) -> None:
        self.id = agent_id
        self.loop: NodeLoop = swarm.world.node(f"agent-{agent_id}")
        self.session = swarm.bus.session(f"agent-{agent_id}", self.loop)
        self.vehicle: ModelVehicle | None = None
        options = AgentOptions(agent_id=agent_id, connect="rehearsal://vehicle", swarm=SWARM,
                               mission_path=None if mission_path is None else str(mission_path),
                               zenoh=ZenohSettings(), log_dir=str(log_dir))

        def vehicle(options: AgentOptions, mission: Mission) -> AutopilotPort:
            self.vehicle = swarm.fleet.vehicle(agent_id, mission)
            return self.vehicle

        ports = AgentPorts(clock=swarm.world.clock, run_blocking=inline, vehicle=vehicle,
                           watchdog=LoopWatchdog, settle_heap=keep_heap)
        self.agent = Agent(options, ports)
        self.task = self.loop.create_task(self.agent.run_node(self.session), name="agent")

    @property
    def exit_code(self) -> int | None:
        return self.task.result() if self.task.done() else None


class VirtualSwarm:
    """Vehicle models for `count` ids (homes on the ground `HOME_SPACING` m apart along
    east, under the mission's start row), one agent per id given in `agents` (each with
    `mission`), and the test's ground; `close()` ends everything."""

    def __init__(self, mission: Path | None, count: int, log_dir: Path,
                 agents: tuple[int, ...] | None = None, heartbeat: bool = True,
                 origin_of: Path | None = None, seed: int = 0) -> None:
        self.world = World()
        self.bus = Bus(self.world, seed=seed)
        self.fleet = FleetModel(self.world.clock)
        reference = load_mission(origin_of or mission) if (origin_of or mission) else None
        assert reference is not None, "a mission (or origin_of) places the homes"
        self.origin = reference.origin
        for k in range(1, count + 1):
            home = np.array([HOME_SPACING * (k - 1), 0.0, 0.0])
            self.fleet.add(k, reference.origin, home, ParameterTable(), STUB_LAG_S)
        self.world.node("sitl").create_task(self.fleet.run(), name="physics")
        self.ground = VirtualGround(self, heartbeat)
        self.log_dir = log_dir
        self.agents: dict[int, VirtualAgent] = {}
        for k in agents if agents is not None else range(1, count + 1):
            self.start_agent(k, mission)

    def start_agent(self, agent_id: int, mission: Path | None) -> VirtualAgent:
        agent = VirtualAgent(self, agent_id, mission, self.log_dir)
        self.agents[agent_id] = agent
        return agent

    def model(self, agent_id: int) -> FlightModel:
        """Vehicle `agent_id`'s model (the SITL stub's state of it)."""
        return self.fleet.models[agent_id]

    def position_enu(self, agent_id: int) -> tuple[float, float, float]:
        return tuple(self.fleet.position_enu(agent_id, self.origin))  # type: ignore[return-value]

    def speed(self, agent_id: int) -> float:
        """Horizontal speed of vehicle `agent_id` (m/s)."""
        v = self.model(agent_id).body.velocity
        return float(np.hypot(v[0], v[1]))

    def run_for(self, seconds: float) -> None:
        self.world.run(until=self.world.now + seconds)

    def run_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        self.world.run(until=self.world.now + timeout, done=done)
        assert done(), f"not within {timeout:g} s: {what}"

    def stop(self, agent_id: int) -> int | None:
        """The agent's stop signal (SIGTERM's); its exit code once it has ended."""
        agent = self.agents[agent_id]
        agent.loop.call_soon(agent.agent.stop.set)
        self.world.run(until=self.world.now + 15.0, done=agent.task.done)
        return agent.exit_code

    def close(self) -> None:
        living = [a for a in self.agents.values() if not a.task.done() and not a.loop.dead]
        for agent in living:
            agent.loop.call_soon(agent.agent.stop.set)
        with contextlib.suppress(Exception):
            self.world.run(until=self.world.now + 15.0,
                           done=lambda: all(a.task.done() for a in living))
        self.world.close()

    def __enter__(self) -> VirtualSwarm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
