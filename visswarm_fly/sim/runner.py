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
`profiles.CLIMB_RATE` to its altitude, not drawn), `HOVER` (hold or swarm off: braking to a
hover, drawn), `GOTO` (flying to a position, drawn), `SWARM` (flown by its SwarmController,
drawn), `DESCEND` (landing at `profiles.LAND_RATE`, not drawn).

The parts: `groups` (the controller groups), `mode_masks` (what the motion modes say, and
the neighbour index), `profiles` (the velocities of the agents no controller flies),
`recording` (the run directory); `Simulation` runs the ticks and carries out the steps.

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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from visswarm_fly.core.world import WorldWatch
from visswarm_fly.decisions.effects import dispatch
from visswarm_fly.mission.interpreter import MissionInterpreter, Order
from visswarm_fly.mission.physical import check_start, check_world_start, jittered_starts
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rundir import RunWriter
from visswarm_fly.sim.agents import CLIMB, DESCEND, GROUND, Control, ControllerPart, SimAgents
from visswarm_fly.sim.groups import controller_groups
from visswarm_fly.sim.interrupt import StopRequest
from visswarm_fly.sim.mode_masks import ModeMasks
from visswarm_fly.sim.neighbours import NeighbourIndex
from visswarm_fly.sim.physics import GROUND_Z, PointMasses
from visswarm_fly.sim.profiles import PROFILE_GAIN, profile_velocities
from visswarm_fly.sim.recording import TickRecorder, run_fields
from visswarm_fly.sim.shared_positions import SharedPositions

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

ARRIVED = 0.05  # m, a climb has arrived within this of its altitude...
SETTLED = 0.01  # m/s, ...and this slow (the swarm has almost no drag to stop a climb)
NOISE_MARGIN = 5.0  # range pre-filter margin in noise standard deviations


@dataclass(frozen=True)
class SimOutcome:
    """What a run ended with: the summary written, and whether Ctrl-C cut it short."""

    summary: dict[str, object]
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
        self.groups, self.group_of, self.local_index = controller_groups(
            mission, self.rng, self.world
        )
        observations = {mission.observation_for(i) for i in mission.agent_ids}
        ranges = [
            o.range + NOISE_MARGIN * o.noise_std for o in observations if o.range is not None
        ]
        self.index = NeighbourIndex(max(ranges) if ranges else None)
        self.heading_rates = np.zeros(n)  # rad/s, what each agent's controller asks for
        for group in self.groups:
            self.heading_rates[group.agents] = group.controller.heading_rates
        self.interpreter = MissionInterpreter(mission)
        # The masks derived from the motion modes, which change only when a step fires or a
        # climb/landing ends, and scratch reused every tick.
        self.masks = ModeMasks(self.mode, self.groups, self.index)
        self._command = np.zeros((n, 3))
        self._gathered: dict[int, FloatArray] = {}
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

    # ------------------------------------------------------------------ actions

    def _seen_positions(self) -> FloatArray:
        """Where the agents' peers see them (N, 3) m ENU: the shared positions (poses with
        their delay) when the mission simulates them, else the true ones."""
        return self.body.p if self.shared is None else self.shared.positions

    def _carry_out(self, order: Order) -> None:
        """The order's requests through the agents' lifecycles, then the controller calls."""
        self.masks.stale = True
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

    def _commands(self) -> FloatArray:
        b, masks = self.body, self.masks
        masks.index_swarm(b.p)  # again only if a fired step changed who is in the swarm
        command = self._command
        command.fill(0.0)
        if self.shared is not None:
            self.shared.tick(b.p, b.v)
        for g, group in enumerate(self.groups):
            wanted = masks.wanted[g]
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
            if whole and masks.everyone_flown:
                command = a  # a fresh array of the controller's: every row is a command
            else:
                command[group.agents[wanted]] = a[wanted]
        # Profiles and the hover brake: velocity tracking, clipped to max_accel by the physics.
        if masks.any_braking:
            braking = masks.braking
            desired = profile_velocities(
                self.mode, b.p, self.agents.climb_to, self.agents.goto_to, self.max_speed
            )
            command[braking] = PROFILE_GAIN * (desired[braking] - b.v[braking])
        return command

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
        masks = self.masks
        if masks.stale:
            masks.refresh()
        if not masks.any_profile:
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
            masks.stale = True

    # ------------------------------------------------------------------ the run

    def run(self, progress: ProgressCallback | None = None) -> SimOutcome:
        """Simulate the mission and write the run directory; Ctrl-C ends it early, cleanly
        (at the end of the tick it lands in: see `interrupt.StopRequest`)."""
        writer = RunWriter(
            self.out_dir, self.mission.name, self.mission.agent_ids, world=self.world is not None
        )
        recorder = TickRecorder(writer, self.ids, self.body, self.masks, self.world, self.groups)
        with StopRequest() as stop:
            summary, interrupted = self._loop(recorder, stop, progress)
        return SimOutcome(summary=summary, interrupted=interrupted, out_dir=self.out_dir)

    def _loop(
        self, recorder: TickRecorder, stop: StopRequest, progress: ProgressCallback | None
    ) -> tuple[dict[str, object], bool]:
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
                    self.masks.indexed = False  # new positions: a new tree (all pairs: only masks)
                t = k / self.control_hz
                # Record first: the steps act on commands, not on this tick's state.
                com, speed = recorder.record(t)
                if k == 0:  # mission time 0: the interpreter switches the swarm on
                    self._carry_out(self.interpreter.start())
                for order in self.interpreter.due(t, com, speed, self.agents.states()):
                    self._carry_out(order)
                    recorder.mark_step(order)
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
                    command, self.masks.moving, self.substeps, self.dt_physics,
                    self.heading_rates,
                )
                self._transitions()
                if progress is not None:
                    progress(t, duration)
        except KeyboardInterrupt:  # off the main thread, or a second Ctrl-C
            interrupted = True
            end = "interrupted"
        wall = time.perf_counter() - started
        extra = run_fields(m, end, interrupted, int(self.body.wall_events.sum()),
                           self.agents.refused, t, wall)
        if self.world is not None:
            extra.update(self.world.summary())
        return recorder.close(extra, plots=self.plots), interrupted
