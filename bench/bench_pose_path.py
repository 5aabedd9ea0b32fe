"""CPU per neighbour pose received and per own fix converted: the agent's per-message work.

    .venv/bin/python bench/bench_pose_path.py [--tree OTHER_CHECKOUT ...]

Times, in a fresh interpreter per tree (alternately, 5 rounds), the CPU seconds
(`time.process_time`) of `NeighbourTable.offer_payload` on real encoded poses (decode,
validation, conversion to ENU) and of the own fix's `geodetic_to_enu`, per call. At 30 Hz
with 24 peers at 10 Hz an agent makes 240 of the first and 30 of the second a second.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

CHILD = r"""
import time
from visswarm_fly.fadar.geodesy import geodetic_to_enu
from visswarm_fly.fadar.messages import Pose, encode_pose
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.mission.schema import Origin
origin = Origin()
table = NeighbourTable(origin, range(1, 26), own_id=1, max_stamp_age=None)
n = 20000
payloads = [encode_pose(Pose(id=2 + k % 24, seq=k, stamp=1.7e9 + k * 0.01,
            lat=50.0764 + 1e-5 * (k % 97), lon=14.418 + 1e-5 * (k % 89), alt=305.25,
            vel_ned=(0.5, -0.25, 0.0), state="swarm")) for k in range(n)]
keys = [f"visswarm/test/pose/{2 + k % 24}" for k in range(n)]
t0 = time.process_time()
for key, payload in zip(keys, payloads):
    table.offer_payload(key, payload, 0.0, 1.7e9, "test")
t1 = time.process_time()
for k in range(n):
    geodetic_to_enu(50.0764 + 1e-6 * k, 14.418, 305.25, origin).reshape(3)
t2 = time.process_time()
assert table.accepted == n, (table.accepted, dict(table.dropped))
print((t1 - t0) / n * 1e6, (t2 - t1) / n * 1e6)
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", action="append", default=[])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    trees = [HERE] + [Path(t).resolve() for t in args.tree]
    got: dict[Path, list[tuple[float, float]]] = {t: [] for t in trees}
    print(f"load average {os.getloadavg()[0]:.2f} before")
    for _ in range(args.rounds):
        for tree in trees:
            env = dict(os.environ, PYTHONPATH=str(tree))
            out = subprocess.run(
                [sys.executable, "-c", CHILD],
                capture_output=True,
                text=True,
                env=env,
                check=True,
                cwd=tree,  # python -c puts the working directory first on sys.path
            )
            pose, fix = (float(x) for x in out.stdout.split())
            got[tree].append((pose, fix))
    print(f"load average {os.getloadavg()[0]:.2f} after")
    for tree, rows in got.items():
        pose = statistics.median(r[0] for r in rows)
        fix = statistics.median(r[1] for r in rows)
        share = (240 * pose + 30 * fix) / 1e6 * 100
        print(f"  {tree!s:28s} pose received {pose:6.1f} us, own fix {fix:6.1f} us CPU per call "
              f"(medians of {len(rows)}): {share:.2f} % of a core at 24 peers")


if __name__ == "__main__":
    main()
