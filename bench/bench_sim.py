"""Real-time factor of the simulator: simulated seconds per wall second, whole run.

"Whole run" is `Simulation(mission, out).run()`: the control loop, the physics, and writing
trajectory.csv, metrics.csv, summary.json and both plots. Numba's compiled kernels are
loaded once by a short warm-up run first (a one-off cost of every process, reported
separately). Scenarios: 25 agents unlimited range (target >= 50x), 100 agents
unlimited (>= 5x), 1000 agents planar with a 15 m range (>= 1x).

    .venv/bin/python bench/bench_sim.py [--rounds 3] [--scale 1.0]

Every round runs each scenario once (rounds interleave the scenarios, so a busy moment
of a shared machine spreads over all of them); per scenario it prints the median, min
and max whole-run factor over the rounds, the median of the loop alone (summary.json's
`real_time_factor`: without the plots and summary), the target and whether the median
meets it, and the load average before and after. `--scale` multiplies the simulated
durations (keep it short on a shared machine).
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml
from record_numbers import number_at  # bench/ itself: the script's directory

from visswarm_fly.json_value import JsonObject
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
    observation: dict[str, object]  # the mission's `observation` keys set
    controller: dict[str, object]  # the mission's `controller` keys set


SCENARIOS = (
    Scenario("25 agents, unlimited range", "shared-goal.yaml", 25, (5, 5, 1), 60.0, 50.0, {}, {}),
    Scenario("100 agents, unlimited range", "shared-goal.yaml", 100, (5, 5, 1), 12.0, 5.0, {}, {}),
    Scenario(
        "1000 agents, planar, 15 m range", "no-goal-planar.yaml", 1000, (5, 5, 1), 3.0, 1.0,
        {"range": 15.0}, {"response": "planar", "s_att": 3.0},
    ),
)


def _mission_data(scenario: Scenario, duration: float) -> JsonObject:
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


def _run(data: JsonObject, out: Path) -> tuple[float, float, dict[str, object]]:
    mission = parse_mission(data, f"bench:{data['name']}")
    started = time.perf_counter()
    outcome = Simulation(mission, out).run()
    wall = time.perf_counter() - started
    return number_at(outcome.summary, "sim_time"), wall, outcome.summary


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="runs per scenario")
    parser.add_argument("--scale", type=float, default=1.0, help="multiply simulated durations")
    args = parser.parse_args()
    print(f"simulator real-time factor ({os.cpu_count()} cores), whole run incl. outputs")
    print(f"  before: {_load()}")
    whole: dict[int, list[float]] = {k: [] for k in range(len(SCENARIOS))}
    loop: dict[int, list[float]] = {k: [] for k in range(len(SCENARIOS))}
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        _run(_mission_data(SCENARIOS[0], 0.2), Path(tmp) / "warmup")
        warmup = time.perf_counter() - started
        print(f"  warm-up (load compiled kernels, first plots): {warmup:.1f} s")
        for r in range(args.rounds):
            for k, scenario in enumerate(SCENARIOS):
                data = _mission_data(scenario, scenario.duration * args.scale)
                sim_time, wall, summary = _run(data, Path(tmp) / f"run{r}-{k}")
                whole[k].append(sim_time / wall)
                loop[k].append(number_at(summary, "real_time_factor"))
            print(f"  round {r + 1}: " + ", ".join(f"{w[-1]:.2f}x" for w in whole.values()))
    print(f"  after: {_load()}")
    print(
        f"  {'scenario':34s} {'sim s':>6s} {'median':>8s} {'min-max':>14s} "
        f"{'loop only':>10s}  target"
    )
    for k, scenario in enumerate(SCENARIOS):
        median = statistics.median(whole[k])
        verdict = "met" if median >= scenario.target else "NOT MET"
        spread = f"{min(whole[k]):.2f}-{max(whole[k]):.2f}x"
        print(
            f"  {scenario.label:34s} {scenario.duration * args.scale:6.1f} {median:7.2f}x "
            f"{spread:>14s} {statistics.median(loop[k]):9.2f}x  >= {scenario.target:g}x "
            f"({median / scenario.target:.2f} of it): {verdict}"
        )


if __name__ == "__main__":
    main()
