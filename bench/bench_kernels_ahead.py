"""The agent's step under numba's JIT and compiled ahead of time, side by side in one run.

    .venv/bin/python bench/bench_kernels_ahead.py [--rounds 3] [--steps 3000]

Each round starts two fresh interpreters, one per `VISSWARM_FLY_KERNELS` mode (`jit`, then
`ahead`: the build `make` makes, visswarm_fly/jit), each of which: imports the agent's step
(`agent.swarm_step`), builds it for `mission/demo.yaml`'s agent 1 (its warm-up steps the
kernels once: numba loads them from its cache), then steps it `--steps` times with 4
neighbours and a target. Printed per mode: CPU s (user + system) of the import, of the
construction and of the whole process to there; CPU µs per step (`time.process_time`);
resident memory (VmRSS) at the end; whether numba was imported. Medians over rounds, the
load average beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MODES = ("jit", "ahead")

_CHILD = """
import json, resource, sys, time
t0 = time.process_time()
import numpy as np
from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.mission.loader import load_mission
t1 = time.process_time()
step = SwarmStep(load_mission(sys.argv[1]), 1)
step.start()
step.set_target((10.0, 0.0, 10.0))
t2 = time.process_time()
rng = np.random.default_rng(0)
here = np.array([0.0, 0.0, 10.0])
near = here + rng.normal(0.0, 6.0, (4, 3))
for _ in range(100):
    step.step(here, np.zeros(3), 0.1, near, 1.0 / 30.0)
n = int(sys.argv[2])
t3 = time.process_time()
for _ in range(n):
    step.step(here, np.zeros(3), 0.1, near, 1.0 / 30.0)
t4 = time.process_time()
rss = next(int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmRSS'))
usage = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"import": t1 - t0, "build": t2 - t1, "step_us": 1e6 * (t4 - t3) / n,
                  "process_to_ready": usage.ru_utime + usage.ru_stime - (t4 - t3),
                  "rss_mb": rss / 1024, "numba": "numba" in sys.modules}))
"""


def run(mode: str, steps: int) -> dict[str, float]:
    env = dict(os.environ, VISSWARM_FLY_KERNELS=mode)
    done = subprocess.run([sys.executable, "-c", _CHILD, str(REPO / "mission" / "demo.yaml"),
                           str(steps)], env=env, capture_output=True, text=True, check=True,
                          cwd=REPO)
    result: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    load0 = os.getloadavg()[0]
    rows: dict[str, list[dict[str, float]]] = {mode: [] for mode in MODES}
    for _ in range(args.rounds):
        for mode in MODES:
            rows[mode].append(run(mode, args.steps))
    load1 = os.getloadavg()[0]
    print(f"agent step (mission/demo.yaml agent 1, 4 neighbours), medians of {args.rounds} "
          f"rounds, load {load0:.1f} -> {load1:.1f}")
    print(f"{'mode':>6} {'import CPU s':>12} {'build CPU s':>11} {'process CPU s':>13} "
          f"{'step CPU us':>11} {'RSS MB':>7} {'numba':>6}")
    for mode, results in rows.items():
        def median(key: str, results: list[dict[str, float]] = results) -> float:
            return statistics.median(r[key] for r in results)
        print(f"{mode:>6} {median('import'):12.2f} {median('build'):11.2f} "
              f"{median('process_to_ready'):13.2f} {median('step_us'):11.1f} "
              f"{median('rss_mb'):7.0f} {bool(results[0]['numba'])!s:>6}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
