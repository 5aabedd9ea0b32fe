"""The simulator as a whole process: `visswarm-fly sim MISSION` from start to exit.

Its figures: the real-time factor of the whole process (interpreter start,
imports, loading numba's cached kernels, the loop, the CSVs, summary and both plots) and
the start-up to the end of the first control tick, both in CPU seconds of the process
(user + system, its own `os.times`), since the machine is shared and wall time moves
with the other processes' load; wall time is printed beside it.

    .venv/bin/python bench/bench_sim_process.py [--rounds 5] [--duration 120]
        [--mission mission/shared-goal.yaml] [--tree OTHER_CHECKOUT ...]

Every round runs the mission once per tree (this checkout first, then each `--tree`,
e.g. a `git worktree add /tmp/old main` of the code before a change), alternately, each
in a fresh interpreter with the tree first on PYTHONPATH; one warm-up run per tree first
fills numba's cache in that tree's `__pycache__`. The child runs the real CLI
(`visswarm_fly.cli.main`) and notes its CPU time when the first `SwarmController.step`
returns (the first tick's command) and at exit.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, os, sys, time
def cpu():
    t = os.times()
    return t.user + t.system
marks = {}
from visswarm_fly.core import swarm_controller as sc
original = sc.SwarmController.step
def step(self, *args, **kwargs):
    result = original(self, *args, **kwargs)
    if "first_tick" not in marks:
        marks["first_tick"] = cpu()
        marks["first_tick_wall"] = time.perf_counter()
    return result
sc.SwarmController.step = step
marks["patched"] = cpu()
from visswarm_fly.cli import main
code = main(sys.argv[2:])
marks["exit"] = cpu()
marks["exit_wall"] = time.perf_counter()
with open(sys.argv[1], "w") as f:
    json.dump(marks, f)
sys.exit(code)
"""


def _run(tree: Path, mission: str, duration: float, out: Path) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    marks = out.with_suffix(".json")
    started = time.perf_counter()
    argv = [sys.executable, "-c", CHILD, str(marks), "sim", mission, "--duration", str(duration)]
    subprocess.run([*argv, "--out", str(out), "--force"], env=env, check=True,
                   stdout=subprocess.DEVNULL, cwd=tree)
    wall = time.perf_counter() - started
    data = json.loads(marks.read_text())
    return {"cpu": data["exit"], "first_tick": data["first_tick"], "wall": wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--duration", type=float, default=120.0, help="simulated s")
    parser.add_argument("--mission", default="mission/shared-goal.yaml")
    parser.add_argument("--tree", action="append", default=[], help="another checkout")
    args = parser.parse_args()
    trees = [HERE] + [Path(t).resolve() for t in args.tree]
    mission = str((HERE / args.mission).resolve())
    print(f"{args.mission}, {args.duration:g} s simulated, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} before")
    results: dict[Path, list[dict[str, float]]] = {t: [] for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for k, tree in enumerate(trees):
            _run(tree, mission, 0.5, Path(tmp) / f"warm{k}")
        for r in range(args.rounds):
            for k, tree in enumerate(trees):
                results[tree].append(_run(tree, mission, args.duration, Path(tmp) / f"r{r}-{k}"))
            print(f"  round {r + 1}: " + ", ".join(
                f"{args.duration / results[t][-1]['cpu']:.1f}x" for t in trees))
    print(f"load average {os.getloadavg()[0]:.2f} after")
    for tree in trees:
        rows = results[tree]
        cpu = statistics.median(r["cpu"] for r in rows)
        first = statistics.median(r["first_tick"] for r in rows)
        wall = statistics.median(r["wall"] for r in rows)
        print(
            f"  {tree!s:30s} CPU {cpu:.2f} s -> {args.duration / cpu:.1f}x real time "
            f"(wall {wall:.2f} s, {args.duration / wall:.1f}x); start to first tick "
            f"{first:.3f} CPU s (medians of {len(rows)})"
        )


if __name__ == "__main__":
    main()
