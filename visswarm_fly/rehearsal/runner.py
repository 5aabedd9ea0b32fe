"""A rehearsal: one mission through the whole flight stack, in one process, on virtual time.

The nodes, each on its own loop of one `World` (virtual_loop.py):

- `sitl`: every vehicle's model (`sitl.flight.FlightModel`, the stub's own, its shipped
  parameters and lag), stepped at the stub's physics rate; homes on the ground under each
  agent's start position; the mission's `world.traffic` reported to every vehicle as the
  stub reports it with `--mission` (ADSB_VEHICLE, traffic.py), mission time 0 at swarm on;
- `agent-<id>`: the onboard agent's own code (`agent.agent.Agent.run_node`: lifecycle,
  control loop, command intake, effects, watchdog, safety, neighbour table, latency
  compensation, publishing), its autopilot port the in-process vehicle model
  (`ModelVehicle`), its watchdog on its loop (`LoopWatchdog`);
- `ground`: the ground station's own code (`ground.station.MissionStation` through a
  `GroundLink`: the prelude, the mission interpreter, command retries, the flight record
  and the run directory);
- `network`: the in-memory bus between them (`Bus`), each link delayed, jittered and lossy
  as the mission's `observation.fadar` says;
- `faults`: the `--fault` specs at their mission times (faults.py);
- `operator`: an operator's actions at their mission times (operator.py: a `mission resume`
  after a failsafe, a test's probe).

Nothing waits on the wall clock; the same mission, seed and faults give the same run
directory byte for byte (summary.json `"source": "rehearsal"`; no wall-clock figure in it).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
from dataclasses import dataclass, field
from pathlib import Path

from visswarm_fly.agent.agent import Agent
from visswarm_fly.agent.autopilot_port import AutopilotPort
from visswarm_fly.agent.heap import keep_heap
from visswarm_fly.agent.options import AgentOptions, AgentPorts
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.runner import EventLog
from visswarm_fly.ground.station import MissionStation, StationOptions
from visswarm_fly.mission.faults import Fault
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rehearsal.bus import Bus, LinkModel
from visswarm_fly.rehearsal.faults import FaultInjector
from visswarm_fly.rehearsal.loop_watchdog import LoopWatchdog
from visswarm_fly.rehearsal.model_vehicle import FleetModel
from visswarm_fly.rehearsal.operator import Action, Operator
from visswarm_fly.rehearsal.stage import AgentNode
from visswarm_fly.rehearsal.traffic import RehearsalTraffic
from visswarm_fly.rehearsal.virtual_loop import World
from visswarm_fly.security.revocations import RevocationHandout
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.timebase import inline

SWARM = "rehearsal"
STUB_LAG_S = 0.1  # the SITL stub's default thrust lag (sitl/fleet.yaml `lag`)
SHUTDOWN_S = 15.0  # virtual s the agents get to end in order after the ground station


@dataclass
class Rehearsal:
    """Rehearse `mission` into `out_dir` (see the module docstring)."""

    mission: Mission
    mission_text: str
    out_dir: Path
    seed: int = 0
    faults: tuple[Fault, ...] = ()
    secure: bool = False  # keys generated in out_dir/keys, every message signed and checked
    actions: tuple[Action, ...] = ()  # the operator's, at their mission times
    codecs: dict[str, Codec] = field(init=False, default_factory=dict)  # node -> its codec
    world: World = field(init=False)
    bus: Bus = field(init=False)
    fleet: FleetModel = field(init=False)
    agents: dict[int, AgentNode] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        logs = (self.out_dir / "ground.log", self.out_dir / "operator.log")
        for stale in (*logs, *sorted(self.out_dir.glob("agents/*"))):
            stale.unlink(missing_ok=True)  # a --force run starts its logs afresh
        (self.out_dir / "mission.yaml").write_text(self.mission_text, encoding="utf-8")
        self.world = World()
        if self.secure:
            self.codecs = self._secure_codecs()
        self.bus = Bus(self.world, seed=self.seed)
        fadar = self.mission.fadar
        self.bus.default_link = LinkModel(fadar.delay, fadar.jitter, fadar.loss)
        self.sitl = self.world.node("sitl")
        self.fleet = FleetModel(self.world.clock, seed=self.seed)
        self.fleet.traffic = RehearsalTraffic.of(self.mission, self.world.clock.monotonic())
        starts = self.mission.swarm.start_positions
        for agent_id, start in zip(self.mission.agent_ids, starts, strict=True):
            # the stub's parameters at their shipped values, one table per vehicle
            self.fleet.add(agent_id, self.mission.origin, start, ParameterTable(), STUB_LAG_S)
        self.ground_loop = self.world.node("ground")
        self.ground_session = self.bus.session("ground", self.ground_loop)
        for agent_id in self.mission.agent_ids:
            self.agents[agent_id] = self._agent_node(agent_id, boot=1)
        self.injector = FaultInjector(self)
        self.operator = Operator(self)
        self.station: MissionStation | None = None

    def _secure_codecs(self) -> dict[str, Codec]:
        """A fresh swarm CA and a key per node (out_dir/keys, issued at the world's start),
        and each node's signing codec with its own replay windows (`operator`: a one-shot
        command's process, with the ground station's key)."""
        import shutil

        from visswarm_fly.security.keydir import agent_name, init_keydir
        from visswarm_fly.security.node import load_node
        from visswarm_fly.security.signed_codec import SignedCodec

        path = self.out_dir / "keys"
        shutil.rmtree(path, ignore_errors=True)
        now = dt.datetime.fromtimestamp(self.world.unix_epoch, dt.UTC)
        keydir = init_keydir(path, self.mission.agent_ids, ("localhost",), now, days=30)
        names = ["ground", *(agent_name(k) for k in self.mission.agent_ids)]
        codecs: dict[str, Codec] = {
            n: SignedCodec(load_node(keydir.path, n, SWARM, now=now)) for n in names}
        # The operator's one-shot commands: the ground key, another process (its own boot)
        codecs["operator"] = SignedCodec(load_node(keydir.path, "ground", SWARM, now=now))
        return codecs

    @property
    def swarm(self) -> str:
        return SWARM

    # ------------------------------------------------------------------ nodes

    def _codec_of(self, name: str, boot: int) -> Codec:
        """Node `name`'s codec in its `boot`-th process: a restarted process loads its key
        again and gets a boot id and replay windows of its own, as a real one does."""
        if not self.secure:
            return PLAIN
        if boot > 1:
            from visswarm_fly.security.node import load_node
            from visswarm_fly.security.signed_codec import SignedCodec

            now = dt.datetime.fromtimestamp(self.world.unix_epoch, dt.UTC)
            self.codecs[name] = SignedCodec(load_node(self.out_dir / "keys", name, SWARM,
                                                      now=now))
        return self.codecs[name]

    def _agent_node(self, agent_id: int, boot: int) -> AgentNode:
        name = f"agent-{agent_id}"
        loop = self.world.node(name if boot == 1 else f"{name}-boot{boot}")
        session = self.bus.session(name, loop)
        # The first boot waits for the ground station's hand-out, as the demo's agents do; a
        # restarted one is started with the mission file, as a service on board would be.
        mission_path = None if boot == 1 else str(self.out_dir / "mission.yaml")
        options = AgentOptions(
            agent_id=agent_id, connect="rehearsal://vehicle", swarm=SWARM,
            mission_path=mission_path,
            zenoh=ZenohSettings(), log_dir=str(self.out_dir / "agents"),
            codec=self._codec_of(name, boot),
        )
        return AgentNode(agent_id, loop, session, Agent(options, self._ports(agent_id)),
                         boots=boot)

    def _ports(self, agent_id: int) -> AgentPorts:
        def vehicle(options: AgentOptions, mission: Mission) -> AutopilotPort:
            v = self.fleet.vehicle(agent_id, mission)
            self.agents[agent_id].vehicle = v
            return v

        return AgentPorts(clock=self.world.clock, run_blocking=inline, vehicle=vehicle,
                          watchdog=LoopWatchdog, settle_heap=keep_heap)

    def start_agent(self, node: AgentNode) -> None:
        node.task = node.loop.create_task(node.agent.run_node(node.session), name="agent")

    def restart_agent(self, agent_id: int) -> AgentNode:
        """A new process for `agent_id` (after a kill): new loop, session and agent."""
        old = self.agents[agent_id]
        node = self._agent_node(agent_id, old.boots + 1)
        self.agents[agent_id] = node
        self.start_agent(node)
        return node

    # ------------------------------------------------------------------ the run

    def run(self) -> dict[str, object]:
        """Rehearse; the summary (also in `out_dir/summary.json`)."""
        clock = self.world.clock
        say = EventLog(self.out_dir / "ground.log", echo=False, clock=clock)
        link = GroundLink(self.ground_session, SWARM, self.mission, self.ground_loop,
                          codec=self.codecs.get("ground", PLAIN), clock=clock)
        options = StationOptions(out_dir=self.out_dir, source="rehearsal")
        station = MissionStation(self.mission, self.mission_text, link, options, say)
        self.station = station
        if self.fleet.traffic is not None:  # traffic time is mission time: 0 at swarm on
            self.fleet.traffic.mission_start = lambda: station.t0
        self.sitl.create_task(self.fleet.run(), name="physics")
        for node in self.agents.values():
            self.start_agent(node)
        self.injector.schedule(station)
        self.operator.schedule(station, self.actions)
        codec = self.codecs.get("ground", PLAIN)

        async def fly() -> int:
            link.start()
            revocations = RevocationHandout.of(self.ground_session, SWARM, codec, station.say)
            if revocations is not None:  # secure mode: the revocation list at 1 Hz
                self.ground_loop.create_task(revocations.run(), name="revocations")
            try:
                return await station.run()
            finally:
                link.close()

        ground = self.ground_loop.create_task(fly(), name="ground")
        try:
            self.world.run(done=ground.done)
            code = ground.result()
            self._stop_agents()
        finally:
            self.operator.close()
            say.close()
            self.world.close()
        summary: dict[str, object] = dict(station.summary)
        summary["exit_status"] = code
        summary["faults"] = self.injector.report()
        summary["landed_by_pilot"] = self.injector.landed_by_pilot
        summary["vehicles"] = {
            str(k): {"mode": m.mode.name, "armed": m.armed, "on_ground": m.on_ground,
                     "events": dict(sorted(m.events.items()))}
            for k, m in sorted(self.fleet.models.items())
        }
        summary["agent_exit"] = {str(k): self._exit_of(n) for k, n in self.agents.items()}
        (self.out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        return summary

    def _stop_agents(self) -> None:
        """The agents end in order (the stop signal a pilot's Ctrl-C would give them)."""
        living = [n for n in self.agents.values() if not n.loop.dead and n.task is not None]
        for node in living:
            node.loop.call_soon(node.agent.stop.set)
        end = self.world.now + SHUTDOWN_S
        with contextlib.suppress(Exception):
            self.world.run(until=end, done=lambda: all(n.task.done() for n in living  # type: ignore[union-attr]
                                                       ))

    @staticmethod
    def _exit_of(node: AgentNode) -> int | str:
        task = node.task
        if node.loop.dead or task is None:
            return "killed"
        if not task.done():
            return "running"
        if task.cancelled() or task.exception() is not None:
            return f"error: {task.exception()!r}"[:200]
        return int(task.result())
