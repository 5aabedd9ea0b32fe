"""Runs per minute of `visswarm-fly sweep`, and the engine's overhead per run.

The study is the range-limit study (mission/sweeps/range-limit.yaml's base mission,
27 agents) cut to `--settings` × `--seeds` runs of `--duration` simulated seconds. Each
configuration is one `visswarm-fly sweep` process into a fresh directory, timed from start
to exit: `local --workers 1`, `local --workers 2`, `dask --workers 2` (a LocalCluster of
2 processes started by the sweep); against the same missions run one after another with
`visswarm-fly sim` (one process each, as a user would without `sweep`).

The overhead per run of an engine is counted in CPU seconds (a shared machine's load
stretches wall time, not CPU time): the CPU time of the whole `sweep` process tree
(getrusage of the children, workers included) per run, minus the CPU time of the same
mission's simulation loop alone (each mission run once more inside this process after a
warm-up, without plots: `Simulation(...).run()` under time.process_time). It is process
start, numba cache loading and warm-up, hand-out, the figures, sweep.csv and sweep.png,
spread over the runs; printed as a share of the mean loop (target < 5 % for 30 s,
~25-agent runs). Its part that every further run costs: the same `local --workers 1`
sweep with twice the seeds, its CPU time beyond the first sweep's over the runs added,
minus their loop (the rest is the fixed cost of starting the workers, once a sweep).

    .venv/bin/python bench/bench_sweep.py [--settings 4] [--seeds 2] [--duration 30]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

if TYPE_CHECKING:  # the package is imported where a run needs it
    from visswarm_fly.sweep.plan import Run

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = [(2.7, 15.0), (3.0, 15.0), (2.7, 20.0), (3.0, 20.0), (3.3, 15.0), (3.3, 20.0)]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _cli(*args: str, cwd: Path) -> tuple[float, float]:
    """(wall s, CPU s of the process tree) of one `visswarm-fly` command."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    start, cpu = time.monotonic(), _children_cpu()
    subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", *args], cwd=cwd, env=env, check=True,
        stdout=subprocess.DEVNULL,
    )
    return time.monotonic() - start, _children_cpu() - cpu


def _loop_cpu(runs: list[Run], source: str, scratch: Path) -> list[float]:
    """CPU s of each run's simulation alone, in this process, after one warm-up."""
    from visswarm_fly.sim.runner import Simulation
    from visswarm_fly.sweep.plan import build_mission
    from visswarm_fly.sweep.worker import one_numba_thread

    one_numba_thread()  # as in a sweep's worker
    missions = [build_mission(run.data, run.agents, source) for run in runs]
    Simulation(missions[0], scratch / "warm", plots=False).run()
    seconds = []
    for k, mission in enumerate(missions):
        start = time.process_time()
        Simulation(mission, scratch / f"loop-{k}", plots=False).run()
        seconds.append(time.process_time() - start)
    return seconds


def _sweep_file(
    folder: Path, settings: int, seeds: int, duration: float, name: str = "bench.yaml"
) -> Path:
    chosen = SETTINGS[:settings]
    s_att = sorted({a for a, _ in chosen})
    ranges = sorted({r for _, r in chosen})
    text = yaml.safe_dump({
        "mission": "limited-range",
        "vary": {"controller.s_att": s_att, "observation.range": ranges},
        "seeds": {"count": seeds, "root": 1},
        "set": {"sim.duration": duration},
    })
    path = folder / name
    path.write_text(text)
    return path


def _report(label: str, runs: int, wall: float, cpu: float, loop: float) -> None:
    overhead = cpu / runs - loop
    print(f"{label:<28} {60 * runs / wall:6.1f} runs/min ({wall:.1f} s wall, {cpu / runs:.2f} "
          f"CPU s a run); overhead {overhead:+.2f} CPU s a run = {100 * overhead / loop:+.0f} % "
          f"of the loop")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--settings", type=int, default=4, help="settings of the grid (<= 6)")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--duration", type=float, default=30.0, help="simulated s a run")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from visswarm_fly.sweep.plan import plan_runs, read_base
    from visswarm_fly.sweep.spec import load_sweep

    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as scratch:
        work = Path(scratch)
        sweep = _sweep_file(work, args.settings, args.seeds, args.duration)
        spec = load_sweep(sweep)
        runs = plan_runs(spec, read_base(spec))
        print(f"{len(runs)} runs of {args.duration:g} s, 27 agents; load {os.getloadavg()[0]:.1f}")
        loops = _loop_cpu(runs, str(spec.mission), work)
        loop = sum(loops) / len(loops)
        print(f"{'the loop alone, in-process':<28} {loop:.2f} CPU s a run")
        missions = work / "missions"
        missions.mkdir()
        wall = cpu = 0.0
        for run in runs:
            path = missions / f"{run.run_id}.yaml"
            path.write_text(yaml.safe_dump(run.data))
            w, c = _cli("sim", str(path), "--out", str(work / "sim" / run.run_id), cwd=work)
            wall, cpu = wall + w, cpu + c
        _report("sim, one after another", len(runs), wall, cpu, loop)
        base_cpu = 0.0
        for engine, workers in (("local", 1), ("local", 2), ("dask", 2)):
            out = work / f"{engine}-{workers}"
            wall, cpu = _cli("sweep", str(sweep), "--engine", engine, "--workers", str(workers),
                             "--out", str(out), cwd=work)
            _report(f"sweep {engine} --workers {workers}", len(runs), wall, cpu, loop)
            if (engine, workers) == ("local", 1):
                base_cpu = cpu
        # the marginal cost of a run: the same sweep with twice the seeds, minus the first
        more = _sweep_file(work, args.settings, 2 * args.seeds, args.duration, "more.yaml")
        _, cpu = _cli("sweep", str(more), "--workers", "1", "--out", str(work / "more"), cwd=work)
        extra = cpu - base_cpu  # the runs added: as many as the first sweep's
        marginal = extra / len(runs) - loop
        print(f"{'a further run (local, 1)':<28} {extra / len(runs):.2f} CPU s; overhead "
              f"{marginal:+.2f} CPU s = {100 * marginal / loop:+.0f} % of the loop")
        print(f"load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
