"""The mission runner: a whole mission in simulated time, written into a run directory.

The start is where the flight's prelude ends: every agent in the air at its start position
(plus uniform jitter), at rest, its lifecycle holding. At mission time 0 the mission
interpreter (`mission.interpreter`, the ground station's own) switches the swarm on; its
steps then say which requests go to which agents, and each agent's own lifecycle
(`agents.SimAgents`: `decisions.lifecycle`, the onboard agent's) accepts or refuses them. A
refusal goes into summary.json `refused` with the lifecycle's reason.

One control tick (every 1/control_hz s of mission time t):

1. update the neighbour index (a k-d tree with a range), record every agent into
   trajectory.csv and the drawn agents into metrics.csv (with a range the metrics reuse
   the index's lists of this instant);
2. ask the interpreter which steps fire (given this tick's centre of mass and swarm speed
   over the drawn agents, and every agent's lifecycle state) and carry their requests out;
3. draw every controlled agent's neighbours (the index again only if a fired step changed
   who is drawn) and call each group's `SwarmController` once (one controller per
   distinct controller+observation config; the same code path the onboard agent flies);
   the positions drawn are the true ones, or with a non-ideal `observation.fadar` the
   delayed, lossy, compensated shared positions of `sim.shared_positions`; with a
   mission `world` each controller is a `core.world.WorldController` (obstacles and the
   outsiders present at t in every agent's picture) and `core.world.WorldWatch` adds the
   closest approaches and contacts to metrics.csv and summary.json;
4. hold that command for physics_hz/control_hz Euler substeps (`physics.PointMasses`: the
   one vehicle model of `visswarm_fly.dynamics`, with the mission's lag, wind and ground).

Per-tick costs outside the controller are kept to compiled calls: the masks derived from
the motion modes are recomputed only when a step fires or a climb or landing ends, and
the all-pairs neighbour lists with them (docs/performance.md, "Simulator").

Motion modes (`agents`): `GROUND` (idle: not drawn, does not move), `CLIMB` (taking off at
CLIMB_RATE to its altitude, not drawn), `HOVER` (hold or swarm off: braking to a hover,
drawn), `GOTO` (flying to a position, drawn), `SWARM` (flown by its SwarmController,
drawn), `DESCEND` (landing at LAND_RATE, not drawn).

Determinism: one numpy Generator seeded from sim.seed draws the start jitter, then (inside
the controllers, in group order, every tick) the observation noise and propulsion draws.
The run ends at sim.duration, when every step has fired and every agent is on the ground,
or on Ctrl-C at the end of the tick it lands in (`interrupt.StopRequest`; what was
simulated is still written).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from visswarm_fly.core.params import ControllerConfig, ObservationConfig
from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.core.world import WorldController, WorldWatch
from visswarm_fly.decisions.effects import dispatch
from visswarm_fly.mission.interpreter import MissionInterpreter, Order
from visswarm_fly.mission.physical import check_start, check_world_start, jittered_starts
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rundir import RunWriter
from visswarm_fly.sim.agents import (
    CLIMB,
    DESCEND,
    GOTO,
    GROUND,
    HOVER,
    SWARM,
    Control,
    ControllerPart,
    SimAgents,
)
from visswarm_fly.sim.interrupt import StopRequest
from visswarm_fly.sim.neighbours import NeighbourIndex
from visswarm_fly.sim.physics import GROUND_Z, PointMasses
from visswarm_fly.sim.shared_positions import SharedPositions

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

CLIMB_RATE = 1.5  # m/s, takeoff climb (PX4's default MPC_TKO_SPEED)
LAND_RATE = 1.0  # m/s, landing descent
PROFILE_GAIN = 4.0  # 1/s, velocity tracking of the takeoff/land/goto profiles and the hover brake
GOTO_GAIN = 0.8  # 1/s, goto velocity per metre still to fly (bounded by sim.max_speed)
CLIMB_GAIN = 0.8  # 1/s, climb velocity per metre still to climb (overdamped with PROFILE_GAIN)
ARRIVED = 0.05  # m, a climb has arrived within this of its altitude...
SETTLED = 0.01  # m/s, ...and this slow (the swarm has almost no drag to stop a climb)
NOISE_MARGIN = 5.0  # range pre-filter margin in noise standard deviations


@dataclass
class _Group:
    """The agents that share one controller + observation config, and their controller."""

    agents: IntArray  # 0-based indices into the simulator's arrays
    controller: SwarmController
    ranged: bool
    active: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))


@dataclass(frozen=True)
class SimOutcome:
    """What a run ended with: the summary written, and whether Ctrl-C cut it short."""

    summary: dict[str, Any]
    interrupted: bool
    out_dir: Path


ProgressCallback = Callable[[float, float], None]  # (sim time s, duration s)


class Simulation:
    """A mission ready to run; `run()` simulates it and writes the run directory."""

    def __init__(self, mission: Mission, out_dir: Path | str, *, plots: bool = True) -> None:
        self.mission = mission
        self.out_dir = Path(out_dir)
        self.plots = plots
        sim = mission.sim
        self.control_hz = sim.control_hz
        self.substeps = sim.physics_hz // sim.control_hz
        self.dt_physics = 1.0 / sim.physics_hz
        self.dt_control = 1.0 / sim.control_hz
        self.ids = np.array(mission.agent_ids, dtype=np.int64)
        n = len(self.ids)
        self.rng = np.random.default_rng(sim.seed)

        starts = jittered_starts(mission, self.rng)
        if mission.swarm.jitter > 0.0:
            check_start(mission, starts)  # where the agents really start
        if mission.world is not None:
            check_world_start(mission, starts)
        self.agents = SimAgents(mission.agent_ids, mission)
        self.mode = self.agents.mode  # the motion modes (changed only by `self.agents`)
        per_agent = [mission.sim_for(i) for i in mission.agent_ids]
        lo = np.full((n, 3), -np.inf)
        hi = np.full((n, 3), np.inf)
        for k, agent_id in enumerate(mission.agent_ids):
            walls = mission.controller_for(agent_id).walls
            if walls is not None:
                lo[k], hi[k] = walls.min, walls.max
        self.body = PointMasses(
            starts,
            max_speed=np.array([s.max_speed for s in per_agent]),
            max_accel=np.array([s.max_accel for s in per_agent]),
            walls_lo=lo,
            walls_hi=hi,
            configs=[s.model() for s in per_agent],
        )
        self.max_speed = np.array([s.max_speed for s in per_agent])
        # The world (mission `world`): its metrics, and every agent seeing it (`core.world`).
        self.world: WorldWatch | None = None
        if mission.world is not None:
            self.world = WorldWatch(mission.world, n, mission.swarm.radius)
        self.groups, self.group_of, self.local_index = self._make_groups()
        observations = {mission.observation_for(i) for i in mission.agent_ids}
        ranges = [
            o.range + NOISE_MARGIN * o.noise_std for o in observations if o.range is not None
        ]
        self.index = NeighbourIndex(max(ranges) if ranges else None)
        self.heading_rates = np.zeros(n)  # rad/s, what each agent's controller asks for
        for group in self.groups:
            self.heading_rates[group.agents] = group.controller.heading_rates
        self.interpreter = MissionInterpreter(mission)
        # Scratch reused every tick, and the masks derived from the motion modes, which
        # change only when a step fires or a climb/landing ends (`_masks_stale`).
        self._command = np.zeros((n, 3))
        self._gathered: dict[int, FloatArray] = {}
        self._masks_stale = True
        self._indexed = False  # the neighbour index holds this tick's positions and swarm
        self._in_swarm = np.zeros(n, dtype=bool)
        self._members = np.zeros(0, dtype=np.int64)
        self._all_in_swarm = False
        self._moving = np.zeros(n, dtype=bool)
        self._braking = np.zeros(n, dtype=bool)
        self._any_braking = False
        self._any_profile = False
        self._wanted: list[npt.NDArray[np.bool_]] = [g.active for g in self.groups]
        self._everyone_flown = False  # every agent in the swarm and flown by its controller
        self._lists: list[tuple[IntArray, IntArray] | None] = [None] * len(self.groups)
        # What the agents draw of each other: the true positions, or (observation.fadar
        # not ideal) the shared positions as a FADAR agent would have received them.
        self.shared: SharedPositions | None = None
        if not mission.fadar.ideal:
            self.shared = SharedPositions(
                mission.fadar, self.body.p, self.body.v, sim.control_hz,
                mission.flight.peer_timeout, sim.seed, mission.flight.silent_peer_hold,
                mission.flight.max_accel,
            )

    def _make_groups(self) -> tuple[list[_Group], IntArray, IntArray]:
        m = self.mission
        configs: dict[tuple[ControllerConfig, ObservationConfig, float], list[int]] = {}
        for k, agent_id in enumerate(m.agent_ids):
            key = (
                m.controller_for(agent_id),
                m.observation_for(agent_id),
                m.sim_for(agent_id).max_accel,
            )
            configs.setdefault(key, []).append(k)
        groups: list[_Group] = []
        group_of = np.zeros(len(self.ids), dtype=np.int64)
        local = np.zeros(len(self.ids), dtype=np.int64)
        for g, ((controller, observation, max_accel), members) in enumerate(configs.items()):
            agents = np.array(members, dtype=np.int64)
            swarm = (
                SwarmController(controller, observation, len(agents), max_accel, self.rng)
                if self.world is None
                else WorldController(
                    controller, observation, len(agents), max_accel, self.rng, self.world.obstacles
                )
            )
            swarm.set_active(None, False)
            groups.append(
                _Group(
                    agents, swarm, observation.range is not None, np.zeros(len(agents), dtype=bool)
                )
            )
            group_of[agents] = g
            local[agents] = np.arange(len(agents))
        return groups, group_of, local

    # ------------------------------------------------------------------ actions

    def _seen_positions(self) -> FloatArray:
        """Where the agents' peers see them (N, 3) m ENU: the shared positions (poses with
        their delay) when the mission simulates them, else the true ones."""
        return self.body.p if self.shared is None else self.shared.positions

    def _carry_out(self, order: Order) -> None:
        """The order's requests through the agents' lifecycles, then the controller calls."""
        self._masks_stale = True
        for call in self.agents.carry_out(order, self._seen_positions()):
            self._control(call)

    def _control(self, call: Control) -> None:
        effect, index = call.effect, call.index
        for g, group in enumerate(self.groups):
            mine = index[self.group_of[index] == g]
            if len(mine) == 0:
                continue
            selection = self.local_index[mine]
            dispatch(effect, ControllerPart(group.controller, selection, self.body.p, mine))

    # ------------------------------------------------------------------ one tick

    def _refresh_masks(self) -> None:
        """Recompute what depends only on the motion modes."""
        mode = self.mode
        controlled = mode == SWARM
        np.logical_or(controlled, (mode == HOVER) | (mode == GOTO), out=self._in_swarm)  # drawn
        self._members = np.flatnonzero(self._in_swarm).astype(np.int64)
        self._all_in_swarm = len(self._members) == len(mode)
        np.not_equal(mode, GROUND, out=self._moving)
        self._any_profile = bool(np.any((mode == CLIMB) | (mode == DESCEND)))
        np.logical_and(self._moving, ~controlled, out=self._braking)  # a profile or the brake
        self._any_braking = bool(self._braking.any())
        self._everyone_flown = bool(controlled.all())
        for g, group in enumerate(self.groups):
            self._wanted[g] = controlled[group.agents]
        self._masks_stale = False
        self._indexed = False

    def _index_swarm(self) -> None:
        """The neighbour index over the drawn agents at their current positions."""
        if self._masks_stale:
            self._refresh_masks()
        if not self._indexed:
            self.index.update(self.body.p, self._in_swarm)
            self._indexed = True

    def _record(self, writer: RunWriter, t: float) -> tuple[FloatArray | None, float | None]:
        """Write tick `t`; return the swarm's centre of mass and speed (None: no swarm)."""
        b = self.body
        writer.add_trajectory(t, self.ids, b.p, b.v)
        self._index_swarm()  # the metrics reuse its range pre-filter lists
        candidates = self.index.candidates(self._members)
        world = None if self.world is None else self._watch_world(t)
        if self._all_in_swarm:
            now = writer.add_metrics(t, b.p, b.v, ids=self.ids, candidates=candidates, world=world)
        else:
            members = self._members
            now = writer.add_metrics(
                t, b.p[members], b.v[members], ids=self.ids[members], candidates=candidates,
                world=world,
            )
        if now is None:
            return None, None
        return now.com, now.speed

    def _watch_world(self, t: float) -> tuple[float, float, int]:
        """The outsiders of tick `t` into every controller's picture; this tick's world
        metrics over the agents in the air (closest obstacle m, closest outsider m, contacts)."""
        assert self.world is not None
        traffic = self.world.outsiders_at(t)
        for group in self.groups:
            assert isinstance(group.controller, WorldController)
            group.controller.outsiders = traffic
        obstacle, outsider = self.world.measure(self.body.p, np.flatnonzero(self._moving))
        return obstacle, outsider, self.world.contacts

    def _commands(self) -> FloatArray:
        b = self.body
        self._index_swarm()  # again only if a fired step changed who is in the swarm
        command = self._command
        command.fill(0.0)
        if self.shared is not None:
            self.shared.tick(b.p, b.v)
        for g, group in enumerate(self.groups):
            wanted = self._wanted[g]
            swarm = group.controller
            if wanted is not group.active:
                if np.any(wanted & ~group.active):
                    swarm.set_active(wanted & ~group.active, True)
                if np.any(~wanted & group.active):
                    swarm.set_active(~wanted & group.active, False)
                group.active = wanted
                self._lists[g] = None
            if not wanted.any():
                continue
            if group.ranged or self._lists[g] is None:
                # All-pairs lists change only with the masks; ranged ones every tick.
                self._lists[g] = self.index.lists(group.agents, wanted, group.ranged)
            lists = self._lists[g]
            assert lists is not None
            neighbours, starts = lists
            if self.shared is not None:
                neighbours, starts = self.shared.keep(neighbours, starts)
            whole = len(group.agents) == b.n  # one group of everyone: no copies
            a = swarm.step(
                b.p if whole else b.p[group.agents],
                b.v if whole else b.v[group.agents],
                b.heading if whole else b.heading[group.agents],
                self._gather(g, neighbours),
                starts,
                self.dt_control,
            )
            if whole and self._everyone_flown:
                command = a  # a fresh array of the controller's: every row is a command
            else:
                command[group.agents[wanted]] = a[wanted]
        # Profiles and the hover brake: velocity tracking, clipped to max_accel by the physics.
        if self._any_braking:
            command[self._braking] = PROFILE_GAIN * (
                self._desired_velocity()[self._braking] - b.v[self._braking]
            )
        return command

    def _desired_velocity(self) -> FloatArray:
        """m/s: the climb, landing and goto profiles' velocities (0: the hover brake)."""
        b, mode, agents = self.body, self.mode, self.agents
        desired = np.zeros((b.n, 3))
        climbing, descending, going = mode == CLIMB, mode == DESCEND, mode == GOTO
        desired[climbing, 2] = np.clip(
            CLIMB_GAIN * (agents.climb_to[climbing] - b.p[climbing, 2]), -CLIMB_RATE, CLIMB_RATE
        )
        desired[descending, 2] = -LAND_RATE
        if going.any():
            v = GOTO_GAIN * (agents.goto_to[going] - b.p[going])
            norm = np.linalg.norm(v, axis=1, keepdims=True)
            cap = self.max_speed[going, None]
            desired[going] = np.where(norm > cap, v * cap / np.maximum(norm, 1e-12), v)
        return desired

    def _gather(self, group: int, neighbours: IntArray) -> FloatArray:
        """Positions of `neighbours` (T, 3), into a buffer kept per group."""
        rows = len(neighbours)
        buffer = self._gathered.get(group)
        if buffer is None or buffer.shape[0] < rows:
            buffer = self._gathered[group] = np.empty((max(rows, 1), 3))
        out = buffer[:rows]
        np.take(self._seen_positions(), neighbours, axis=0, out=out)
        return out

    def _transitions(self) -> None:
        if self._masks_stale:
            self._refresh_masks()
        if not self._any_profile:
            return
        b = self.body
        speed = np.linalg.norm(b.v, axis=1)
        arrived = (
            (self.mode == CLIMB)
            & (np.abs(self.agents.climb_to - b.p[:, 2]) < ARRIVED)
            & (speed < SETTLED)
        )
        landed = (self.mode == DESCEND) & (b.p[:, 2] <= GROUND_Z + 1e-3)
        if arrived.any() or landed.any():
            self.agents.arrived(arrived, landed)  # on_airborne -> hold, on_landed -> idle
            b.v[landed] = 0.0
            self._masks_stale = True

    # ------------------------------------------------------------------ the run

    def run(self, progress: ProgressCallback | None = None) -> SimOutcome:
        """Simulate the mission and write the run directory; Ctrl-C ends it early, cleanly
        (at the end of the tick it lands in: see `interrupt.StopRequest`)."""
        writer = RunWriter(
            self.out_dir, self.mission.name, self.mission.agent_ids, world=self.world is not None
        )
        with StopRequest() as stop:
            summary, interrupted = self._loop(writer, stop, progress)
        return SimOutcome(summary=summary, interrupted=interrupted, out_dir=self.out_dir)

    def _loop(
        self, writer: RunWriter, stop: StopRequest, progress: ProgressCallback | None
    ) -> tuple[dict[str, Any], bool]:
        m = self.mission
        duration = m.sim.duration
        ticks = math.floor(duration * self.control_hz + 1e-9)
        started = time.perf_counter()
        interrupted = False
        end = "duration"
        t = 0.0
        try:
            for k in range(ticks + 1):
                if self.index.query_range is not None:
                    self._indexed = False  # new positions: a new tree (all pairs: only masks)
                t = k / self.control_hz
                # Record first: the steps act on commands, not on this tick's state.
                com, speed = self._record(writer, t)
                if k == 0:  # mission time 0: the interpreter switches the swarm on
                    self._carry_out(self.interpreter.start())
                for order in self.interpreter.due(t, com, speed, self.agents.states()):
                    self._fire(writer, order)
                if k == ticks:
                    break
                if stop.requested:  # Ctrl-C: end on a whole tick
                    interrupted = True
                    end = "interrupted"
                    break
                if self.interpreter.finished and m.steps and np.all(self.mode == GROUND):
                    end = "landed"
                    break
                command = self._commands()
                self.body.advance(
                    command, self._moving, self.substeps, self.dt_physics, self.heading_rates
                )
                self._transitions()
                if progress is not None:
                    progress(t, duration)
        except KeyboardInterrupt:  # off the main thread, or a second Ctrl-C
            interrupted = True
            end = "interrupted"
        wall = time.perf_counter() - started
        extra: dict[str, Any] = {
            "end": end,
            "interrupted": interrupted,
            "seed": m.sim.seed,
            "radius": m.swarm.radius,  # m, the spheres `visswarm-fly view` draws
            "physics_hz": m.sim.physics_hz,
            "control_hz": m.sim.control_hz,
            "wall_events": int(self.body.wall_events.sum()),
            "steps_total": len(m.steps),
            "refused": [r.as_json() for r in self.agents.refused],
            "sim_time": round(t, 4),
            "wall_time": round(wall, 3),
            "real_time_factor": round(t / wall, 2) if wall > 0 else None,
        }
        if self.world is not None:
            extra.update(self.world.summary())
        return writer.close(extra, plots=self.plots), interrupted

    def _fire(self, writer: RunWriter, order: Order) -> None:
        assert order.step is not None
        self._carry_out(order)
        writer.mark_step(order.time, order.step.index, order.how, order.step.name,
                         action=order.step.action)
