"""Where a simulator control tick goes at scale: wall and CPU time per part, per tick.

    .venv/bin/python bench/bench_tick_parts.py [--agents 1000] [--duration 3] [--range 15]

The 1000-agent scenario of bench_sim.py (no-goal-planar.yaml, planar response, S_att 3.0,
a flat grid at 6 m with 0.2 m jitter; `--range` m detection range) for `--duration`
simulated seconds, without plots, after a 0.1 s warm-up run. Each part is timed by
wrapping its method (the code is not changed): the neighbour index (`NeighbourIndex.update`,
k-d tree + CSR lists), the controllers (`SwarmController.step`, parallel from 32 agents:
its CPU time is both threads'), the neighbour gather, trajectory and metrics rows and the
physics. CPU is the process's (`time.process_time`, all threads); the peak RSS at the end.
"""

from __future__ import annotations

import argparse
import functools
import os
import resource
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import ParamSpec, TypeVar

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_sim
from record_numbers import number_at

from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.rundir.writer import RunWriter
from visswarm_fly.sim import runner
from visswarm_fly.sim.neighbours import NeighbourIndex
from visswarm_fly.sim.physics import PointMasses

PARTS = {
    "neighbour index (update)": (NeighbourIndex, "update"),
    "neighbour lists (lists)": (NeighbourIndex, "lists"),
    "controllers (SwarmController.step)": (SwarmController, "step"),
    "gather neighbour positions": (runner.Simulation, "_gather"),
    "trajectory rows": (RunWriter, "add_trajectory"),
    "metrics row": (RunWriter, "add_metrics"),
    "physics (PointMasses.advance)": (PointMasses, "advance"),
}
spent: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0])

P = ParamSpec("P")
R = TypeVar("R")


def _timed(label: str, method: Callable[P, R]) -> Callable[P, R]:
    @functools.wraps(method)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        w, c = time.perf_counter(), time.process_time()
        try:
            return method(*args, **kwargs)
        finally:
            spent[label][0] += time.perf_counter() - w
            spent[label][1] += time.process_time() - c

    return wrapper


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--range", type=float, default=15.0)
    args = parser.parse_args()
    scenario = bench_sim.Scenario(
        "scale", "no-goal-planar.yaml", args.agents, (5, 5, 1), args.duration, 1.0,
        {"range": args.range}, {"response": "planar", "s_att": 3.0},
    )
    with tempfile.TemporaryDirectory() as tmp:
        warm = parse_mission(bench_sim._mission_data(scenario, 0.1), "warm-up")
        runner.Simulation(warm, Path(tmp) / "warm", plots=False).run()
        for label, (owner, name) in PARTS.items():
            setattr(owner, name, _timed(label, getattr(owner, name)))
        mission = parse_mission(bench_sim._mission_data(scenario, args.duration), "bench")
        w, c = time.perf_counter(), time.process_time()
        summary = runner.Simulation(mission, Path(tmp) / "run", plots=False).run().summary
        wall, cpu = time.perf_counter() - w, time.process_time() - c
    ticks = round(number_at(summary, "sim_time") * 30)
    load = os.getloadavg()[0]
    print(f"{args.agents} agents, {args.range:g} m range, {summary['sim_time']} s simulated "
          f"({ticks} ticks) on {os.cpu_count()} cores, load average {load:.1f}")
    print(f"  whole run (no plots): wall {wall:.2f} s = {args.duration / wall:.2f}x real time, "
          f"CPU {cpu:.2f} s = {args.duration / cpu:.2f}x")
    print(f"  {'part':36s} {'wall ms/tick':>13s} {'CPU ms/tick':>12s}")
    for label, (pw, pc) in spent.items():
        print(f"  {label:36s} {1e3 * pw / ticks:13.2f} {1e3 * pc / ticks:12.2f}")
    print(f"  {'whole tick':36s} {1e3 * wall / ticks:13.2f} {1e3 * cpu / ticks:12.2f}")
    print(f"  peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
