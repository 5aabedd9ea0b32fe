"""How fast a rehearsal runs: virtual seconds of the whole flight stack per CPU second.

    .venv/bin/python bench/bench_rehearse.py [--rounds 2] [--duration 40]

Scenarios: the 5-agent demo (target >= 20x) and a 25-agent shared goal on a 5x5 grid
(target >= 3x), plain codec. Each rehearsal is `Rehearsal.run()` in this process (the
agents', ground station's and vehicle model's code, the run directory with its plots),
after one warm-up rehearsal that loads the compiled kernels; the figure is the world's
virtual time (from the first agent's start to the last one's end) over the CPU time
(user + system) the run took, with the load average beside it. Wall time is printed too
but is not comparable on a shared machine.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

import yaml

from visswarm_fly.json_value import JsonValue
from visswarm_fly.mission.bundled import resolve_mission
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.rehearsal.runner import Rehearsal


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def demo_text() -> str:
    return resolve_mission("demo").read_text(encoding="utf-8")


def grid_text(duration: float) -> str:
    data: JsonValue = yaml.safe_load(demo_text())
    flight = data.get("flight") if isinstance(data, dict) else None
    sim = data.get("sim") if isinstance(data, dict) else None
    if not isinstance(data, dict) or not isinstance(flight, dict) or not isinstance(sim, dict):
        raise TypeError("the demo mission: not a mapping with `flight` and `sim` mappings")
    data["name"] = "shared-goal-25"
    data["swarm"] = {"agents": 25, "radius": 0.5, "start": {
        "grid": {"shape": [5, 5, 1], "spacing": 6.0, "center": [12.0, 12.0, 10.0]}}}
    flight["geofence"] = {"min": [-30.0, -30.0, -1.0], "max": [80.0, 80.0, 25.0]}
    sim["duration"] = duration
    data["steps"] = [
        {"at": 0.0, "target": {"agents": "all", "position": [40.0, 40.0, 10.0]}},
        {"at": duration, "land": {"agents": "all"}},
    ]
    return yaml.safe_dump(data, sort_keys=False)


def rehearse(text: str, out: Path) -> dict[str, float]:
    mission = parse_mission(yaml.safe_load(text), "bench.yaml")
    cpu, wall = _cpu(), time.perf_counter()
    rehearsal = Rehearsal(mission, text, out)
    rehearsal.run()
    cpu, wall = _cpu() - cpu, time.perf_counter() - wall
    virtual = rehearsal.world.now
    return {"virtual_s": virtual, "cpu_s": cpu, "wall_s": wall, "factor": virtual / cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--duration", type=float, default=40.0, help="the 25-agent mission, s")
    args = parser.parse_args()
    scenarios = {"demo, 5 agents": (demo_text(), 20.0),
                 "shared goal, 25 agents": (grid_text(args.duration), 3.0)}
    with tempfile.TemporaryDirectory() as tmp:
        rehearse(demo_text(), Path(tmp) / "warm-up")
        load_before = os.getloadavg()[0]
        results: dict[str, list[dict[str, float]]] = {name: [] for name in scenarios}
        for k in range(args.rounds):
            for name, (text, _) in scenarios.items():
                results[name].append(rehearse(text, Path(tmp) / f"{k}-{len(results[name])}"))
        load_after = os.getloadavg()[0]
    print(f"load average {load_before:.2f} before, {load_after:.2f} after")
    for name, (_, target) in scenarios.items():
        runs = results[name]
        factor = statistics.median(r["factor"] for r in runs)
        cpu = statistics.median(r["cpu_s"] for r in runs)
        wall = statistics.median(r["wall_s"] for r in runs)
        verdict = "met" if factor >= target else "NOT met"
        print(f"{name}: {runs[0]['virtual_s']:.1f} virtual s, CPU {cpu:.2f} s (wall {wall:.2f} s):"
              f" {factor:.1f}x per CPU s (target >= {target:g}x: {verdict})")


if __name__ == "__main__":
    main()
