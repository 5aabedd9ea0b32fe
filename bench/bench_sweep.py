"""Runs per minute of `visswarm-fly sweep`, and the engine's overhead per run (issue 13).

The study is the range-limit study (mission/sweeps/range-limit.yaml's base mission,
27 agents) cut to `--settings` × `--seeds` runs of `--duration` simulated seconds. Each
configuration is one `visswarm-fly sweep` process into a fresh directory, timed from start
to exit: `local --workers 1`, `local --workers 2`, `dask --workers 2` (a LocalCluster of
2 processes started by the sweep); against the same missions run one after another with
`visswarm-fly sim` (one process each, as a user would without `sweep`).

The overhead per run of an engine is (its wall time × its workers − the sum of the runs'
own loop times, summary.json `wall_time`) / runs: process start, numba cache loading and
warm-up, hand-out, the figures, sweep.csv and sweep.png, spread over the runs; printed as
a share of the mean run's loop time (target < 5 % for 30 s, ~25-agent runs).

    .venv/bin/python bench/bench_sweep.py [--settings 4] [--seeds 2] [--duration 30]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
SETTINGS = [(2.7, 15.0), (3.0, 15.0), (2.7, 20.0), (3.0, 20.0), (3.3, 15.0), (3.3, 20.0)]


def _cli(*args: str, cwd: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    start = time.monotonic()
    subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", *args], cwd=cwd, env=env, check=True,
        stdout=subprocess.DEVNULL,
    )  # fmt: skip
    return time.monotonic() - start


def _sweep_file(folder: Path, settings: int, seeds: int, duration: float) -> Path:
    chosen = SETTINGS[:settings]
    s_att = sorted({a for a, _ in chosen})
    ranges = sorted({r for _, r in chosen})
    text = yaml.safe_dump({
        "mission": "limited-range",
        "vary": {"controller.s_att": s_att, "observation.range": ranges},
        "seeds": {"count": seeds, "root": 1},
        "set": {"sim.duration": duration},
    })  # fmt: skip
    path = folder / "bench.yaml"
    path.write_text(text)
    return path


def _loop_seconds(out: Path) -> list[float]:
    return [
        float(json.loads(p.read_text())["wall_time"])
        for p in sorted(out.glob("run-*/summary.json"))
    ]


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
        missions = work / "missions"
        missions.mkdir()
        sequential = 0.0
        loops: list[float] = []
        for run in runs:
            path = missions / f"{run.run_id}.yaml"
            path.write_text(yaml.safe_dump(run.data))
            sequential += _cli("sim", str(path), "--out", str(work / "sim" / run.run_id), cwd=work)
            loops.append(json.loads((work / "sim" / run.run_id / "summary.json").read_text())[
                "wall_time"])  # fmt: skip
        mean_loop = sum(loops) / len(loops)
        print(f"{'sim, one after another':<28} {60 * len(runs) / sequential:6.1f} runs/min "
              f"({sequential:.1f} s; a run's loop {mean_loop:.2f} s)")  # fmt: skip
        for engine, workers in (("local", 1), ("local", 2), ("dask", 2)):
            out = work / f"{engine}-{workers}"
            wall = _cli("sweep", str(sweep), "--engine", engine, "--workers", str(workers),
                        "--out", str(out), cwd=work)  # fmt: skip
            own = _loop_seconds(out)
            overhead = (wall * workers - sum(own)) / len(own)
            print(f"{f'sweep {engine} --workers {workers}':<28} {60 * len(runs) / wall:6.1f} "
                  f"runs/min ({wall:.1f} s); overhead {overhead:.2f} s a run = "
                  f"{100 * overhead / (sum(own) / len(own)):.0f} % of its loop")  # fmt: skip
        print(f"load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
