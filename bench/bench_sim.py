"""Real-time factor of the simulator: simulated seconds per wall second, whole run.

"Whole run" is `Simulation(mission, out).run()`: the control loop, the physics, and writing
trajectory.csv, metrics.csv, summary.json and both plots. Numba's compiled kernels are
loaded once by a short warm-up run first (a one-off cost of every process, reported
separately). Scenarios (issue 3): 25 agents unlimited range (target >= 50x), 100 agents
unlimited (>= 5x), 1000 agents planar with a 15 m range (>= 1x).

    .venv/bin/python bench/bench_sim.py [--scale 1.0]

`--scale` multiplies the simulated durations (keep it short on a shared machine).
"""

from __future__ import annotations

import argparse
import copy
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.sim.agent_count import grid_positions
from visswarm_fly.sim.runner import Simulation

MISSIONS = Path(__file__).resolve().parent.parent / "mission"


@dataclass(frozen=True)
class Scenario:
    label: str
    base: str  # mission file the scenario starts from
    agents: int
    grid: tuple[int, int, int]  # shape class of the start (flat or layered)
    duration: float  # simulated s
    target: float  # real-time factor wanted
    observation: dict[str, Any]
    controller: dict[str, Any]


SCENARIOS = (
    Scenario("25 agents, unlimited range", "shared-goal.yaml", 25, (5, 5, 1), 60.0, 50.0, {}, {}),
    Scenario("100 agents, unlimited range", "shared-goal.yaml", 100, (5, 5, 1), 12.0, 5.0, {}, {}),
    Scenario(
        "1000 agents, planar, 15 m range", "no-goal-planar.yaml", 1000, (5, 5, 1), 3.0, 1.0,
        {"range": 15.0}, {"response": "planar", "s_att": 3.0},
    ),
)  # fmt: skip


def _mission_data(scenario: Scenario, duration: float) -> dict[str, Any]:
    data = yaml.safe_load((MISSIONS / scenario.base).read_text(encoding="utf-8"))
    data = copy.deepcopy(data)
    grid = data["swarm"]["start"]["grid"]
    positions = grid_positions(scenario.agents, scenario.grid, grid["spacing"], grid["center"])
    data["swarm"]["agents"] = scenario.agents
    data["swarm"]["start"] = {"positions": [list(p) for p in positions], "jitter": 0.2}
    data.setdefault("observation", {}).update(scenario.observation)
    data.setdefault("controller", {}).update(scenario.controller)
    data["sim"]["duration"] = duration
    return data


def _run(data: dict[str, Any], out: Path) -> tuple[float, float, dict[str, Any]]:
    mission = parse_mission(data, f"bench:{data['name']}")
    started = time.perf_counter()
    outcome = Simulation(mission, out).run()
    wall = time.perf_counter() - started
    return float(outcome.summary["sim_time"]), wall, outcome.summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=1.0, help="multiply simulated durations")
    args = parser.parse_args()
    print(f"simulator real-time factor ({os.cpu_count()} cores), whole run incl. outputs")
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        _run(_mission_data(SCENARIOS[0], 0.2), Path(tmp) / "warmup")
        warmup = time.perf_counter() - started
        print(f"  warm-up (load compiled kernels, first plots): {warmup:.1f} s")
        for k, scenario in enumerate(SCENARIOS):
            data = _mission_data(scenario, scenario.duration * args.scale)
            sim_time, wall, summary = _run(data, Path(tmp) / f"run{k}")
            factor = sim_time / wall
            verdict = "ok" if factor >= scenario.target else "BELOW TARGET"
            print(
                f"  {scenario.label:34s} {sim_time:5.1f} s sim in {wall:6.2f} s wall: "
                f"{factor:7.2f}x (target >= {scenario.target:g}x, {factor / scenario.target:4.2f} "
                f"of it) {verdict}; loop only {summary['real_time_factor']}x"
            )


if __name__ == "__main__":
    main()
