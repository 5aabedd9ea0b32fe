"""Semantic observation benchmark: one agent's step (render + response) with a world.

    .venv/bin/python bench/bench_semantic.py [--seconds S]

Scene: the centre agent of a 5×5 grid at 6 m (24 peers) at 8 m altitude, heading 0.3 rad,
181×360 pixels, among 18 poles (radius 0.3-0.5 m, 15 m tall, 4-30 m away, seeded) and two
boxes (a building and a wall), obstacle range 30 m, the obstacle class's default response
(the near law, with the renderer's depth and a velocity of (2, 0.5) m/s in L). Figures,
in µs per step, median over single calls taken in interleaved slices: CPU time of the
calling thread (and wall time beside it), with the load average, since the machine may be shared:

- world step: `render_semantic` + `semantic_acceleration` with the obstacles;
- its render alone, and its response alone;
- no-world step: the same two calls with peers only (today's renderer inside), with the
  classes None (a mission without a world) and with them set;
- today: `render_observation` + `visual_acceleration` on the same peers;
- the reference (visswarm_fly/core/reference_semantic.py, every pixel against every primitive)
  for scale.

Then the simulator's whole vision step of 25 agents (the forest mission's 5×5 grid, each
seeing the other 24), CPU time of the process (`time.process_time`) per step, median over
interleaved slices, with the ratio to the first:

- no world, before: `core.swarm_controller.SwarmController.step`, the batched peers-only
  step: the code path a mission without `world` runs (the simulator picks it then);
- no world, after: `core.world.WorldController.step` with nothing in the world (the agents
  one after the other through the semantic API);
- the forest: `WorldController.step` among the forest's 25 poles.
Benchmarks print; no test asserts time.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from visswarm_fly.core import render_observation, visual_acceleration
from visswarm_fly.core.obstacles import empty_obstacles, obstacle_arrays
from visswarm_fly.core.params import OBSTACLE_RESPONSE, OUTSIDER_RESPONSE
from visswarm_fly.core.reference_semantic import reference_semantic
from visswarm_fly.core.semantic import render_semantic, semantic_acceleration
from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.core.world import WorldController
from visswarm_fly.mission.bundled import resolve_mission
from visswarm_fly.mission.loader import load_mission

RESOLUTION = (181, 360)
HEADING = 0.3
POSITION = np.array([0.0, 0.0, 8.0])
RANGE = 30.0


def world() -> tuple[np.ndarray, SimpleNamespace]:
    """(peers (24, 3) in L, obstacles in W): the bench scene."""
    grid = np.array([[x, y, 0.0] for x in range(-2, 3) for y in range(-2, 3) if (x, y) != (0, 0)])
    c, s = np.cos(HEADING), np.sin(HEADING)
    peers_w = grid * 6.0
    peers_l = np.column_stack(
        [
            c * peers_w[:, 0] + s * peers_w[:, 1],
            -s * peers_w[:, 0] + c * peers_w[:, 1],
            peers_w[:, 2],
        ]
    )
    rng = np.random.default_rng(25)
    poles: list[list[float]] = []
    while len(poles) < 18:
        x, y = rng.uniform(-30.0, 30.0, 2)
        near_agent = np.min(np.hypot(peers_w[:, 0] - x, peers_w[:, 1] - y)) < 2.0
        if 4.0 <= np.hypot(x, y) <= 30.0 and not near_agent:
            poles.append([x, y, float(rng.uniform(0.3, 0.5)), 0.0, 15.0])
    boxes = np.array([[18.0, -6.0, 0.0, 24.0, -2.0, 12.0], [-25.0, 10.0, 0.0, -5.0, 11.0, 4.0]])
    obstacles = SimpleNamespace(cylinders=np.array(poles), boxes=boxes, spheres=np.zeros((0, 4)))
    return np.ascontiguousarray(peers_l), obstacles


def medians_us(calls: dict[str, Callable[[], object]], seconds: float, rounds: int = 40
               ) -> dict[str, tuple[float, float]]:
    """(median CPU time, median wall time) of single calls (µs), the calls taking turns in
    `rounds` slices so a burst of other work lands on all of them alike."""
    cpu: dict[str, list[float]] = {name: [] for name in calls}
    wall: dict[str, list[float]] = {name: [] for name in calls}
    for call in calls.values():
        for _ in range(3):
            call()
    for _ in range(rounds):
        for name, call in calls.items():
            deadline = time.perf_counter() + seconds / rounds
            while time.perf_counter() < deadline:
                t0 = time.thread_time_ns()
                w0 = time.perf_counter_ns()
                call()
                wall[name].append((time.perf_counter_ns() - w0) / 1000.0)
                cpu[name].append((time.thread_time_ns() - t0) / 1000.0)
    return {name: (statistics.median(cpu[name]), statistics.median(wall[name])) for name in calls}


def controller_steps() -> dict[str, Callable[[], object]]:
    """The three 25-agent vision steps of the module docstring, ready to call."""
    mission = load_mission(resolve_mission(Path("forest")))
    assert mission.world is not None
    n = mission.swarm.agents
    p = np.array(mission.swarm.start_positions, dtype=np.float64)
    v = np.tile([2.0, 0.5, 0.0], (n, 1))
    psi = np.zeros(n)
    others = np.concatenate([np.delete(p, i, axis=0) for i in range(n)])
    starts = np.arange(0, n * n, n - 1, dtype=np.int64)[: n + 1]
    bare = dataclasses.replace(mission.observation, obstacle=None, outsider=None)
    c, a_max = mission.controller, mission.sim.max_accel
    before = SwarmController(c, bare, n, a_max, np.random.default_rng(1))
    after = WorldController(c, bare, n, a_max, np.random.default_rng(1), empty_obstacles())
    forest = WorldController(c, mission.observation, n, a_max, np.random.default_rng(1),
                             obstacle_arrays(mission.world.obstacles))
    dt = 1.0 / mission.sim.control_hz
    return {
        "no world, before (SwarmController.step, 25 agents)": lambda: before.step(
            p, v, psi, others, starts, dt
        ),
        "no world, after (WorldController.step, empty world)": lambda: after.step(
            p, v, psi, others, starts, dt
        ),
        "forest (WorldController.step, 25 poles)": lambda: forest.step(
            p, v, psi, others, starts, dt
        ),
    }


def process_medians_us(calls: dict[str, Callable[[], object]], seconds: float,
                       rounds: int = 20) -> dict[str, float]:
    """Median process CPU time of single calls (µs), the calls taking turns in slices."""
    cpu: dict[str, list[float]] = {name: [] for name in calls}
    for call in calls.values():
        for _ in range(3):
            call()
    for _ in range(rounds):
        for name, call in calls.items():
            deadline = time.perf_counter() + seconds / rounds
            while time.perf_counter() < deadline:
                t0 = time.process_time_ns()
                call()
                cpu[name].append((time.process_time_ns() - t0) / 1000.0)
    return {name: statistics.median(cpu[name]) for name in calls}


def _load(before: tuple[float, float, float], after: tuple[float, float, float]) -> str:
    b, a = (f"{x[0]:.2f}/{x[1]:.2f}/{x[2]:.2f}" for x in (before, after))
    return f"load average 1/5/15 min: before {b}, after {a} on {os.cpu_count()} cores"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="time per figure (s)")
    args = parser.parse_args()
    peers, obstacles = world()
    cls = OBSTACLE_RESPONSE
    depth = np.empty(RESOLUTION)  # the obstacle pixels' hit distances (the near law's input)
    velocity = (2.0, 0.5)  # m/s in L (the near law's lookahead)

    def render() -> np.ndarray:
        return render_semantic(
            peers, 0.5, None, None, obstacles, POSITION, HEADING, RANGE, RESOLUTION, depth
        )

    image = render()
    counts = np.bincount(image.ravel(), minlength=4)
    print(
        f"scene: {len(peers)} peers, {len(obstacles.cylinders)} poles, "
        f"{len(obstacles.boxes)} boxes; pixels peer {counts[1]}, obstacle {counts[2]}"
    )
    calls: dict[str, Callable[[], object]] = {
        f"world step (render + response, law {cls.law})": lambda: semantic_acceleration(
            render(), 80.0, 2.7, "spherical", cls, None, depth, velocity
        ),
        "  render_semantic alone": render,
        "  semantic_acceleration alone": lambda: semantic_acceleration(
            image, 80.0, 2.7, "spherical", cls, None, depth, velocity
        ),
        "no-world step (semantic API, classes None)": lambda: semantic_acceleration(
            render_semantic(peers, 0.5), 80.0, 2.7, "spherical", None, None
        ),
        "no-world step (semantic API, classes set)": lambda: semantic_acceleration(
            render_semantic(peers, 0.5), 80.0, 2.7, "spherical", cls, OUTSIDER_RESPONSE
        ),
        "today (render_observation + visual_acceleration)": lambda: visual_acceleration(
            render_observation(peers, 0.5), 80.0, 2.7, "spherical"
        ),
    }
    load_before = os.getloadavg()
    figures = medians_us(calls, args.seconds)
    load_after = os.getloadavg()
    for name, (cpu_us, wall_us) in figures.items():
        print(f"{name:52s} {cpu_us:8.1f} µs CPU  ({wall_us:8.1f} µs wall)")
    t0 = time.thread_time()
    reference_semantic(
        peers,
        0.5,
        np.zeros((0, 3)),
        np.zeros(0),
        obstacles.cylinders,
        obstacles.boxes,
        obstacles.spheres,
        POSITION,
        HEADING,
        RANGE,
        RESOLUTION,
    )
    print(f"{'reference render (one call)':52s} {(time.thread_time() - t0) * 1e6:8.0f} µs CPU")
    print(_load(load_before, load_after))
    steps = controller_steps()
    load_before = os.getloadavg()
    step_figures = process_medians_us(steps, args.seconds)
    load_after = os.getloadavg()
    first = next(iter(step_figures.values()))
    for name, cpu_us in step_figures.items():
        print(f"{name:52s} {cpu_us:8.0f} µs CPU  (x{cpu_us / first:.2f})")
    print(_load(load_before, load_after))


if __name__ == "__main__":
    main()
