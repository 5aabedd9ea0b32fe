"""`make test`'s pytest run in three lanes side by side.

The tests marked `integration` run on the wall clock: real processes, real MAVSDK, real
Zenoh (what only they can show; each with generous bounds and the shipped timeouts). They
mostly wait, so two real-time lanes run them, split by directory (`REAL_TIME_A`, and every
other one in B); each directory keeps its own port range (tests/ports.py), and both demo
flights are in B, so two lanes never reach for the same ports. Lane "virtual" runs
everything else: unit tests, the rehearsed flights on virtual time, the CPU-bound runs (a
wheel built and installed, sweeps, pages in a browser), none of which cares when it runs.
It runs at the lowest scheduling priority (nice 19), so that it takes only what the
real-time lanes leave: a real flight's processes are never kept waiting by it.

    python tests/lanes.py [PYTEST ARGS...]    # what `make test` runs; exit 1 if a lane failed

The real-time lanes write their output to .pytest-real-time-{a,b}.log, printed at the end.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOWEST = 19  # nice
# Real-time lane A; lane B runs every other real-time test (the demo flights among them).
REAL_TIME_A = ["tests/agent", "tests/cli", "tests/dashboard", "tests/fadar", "tests/ground",
               "tests/launch", "tests/security"]  # fmt: skip
IN_B = ["tests/ground/test_flight.py"]  # the demo interrupted: beside the other demo flights


def _lowest_priority() -> None:
    os.nice(LOWEST)


def main(argv: list[str]) -> int:
    pytest = [sys.executable, "-m", "pytest", *argv]
    real_time = [*pytest, "-m", "integration"]
    others = sorted(f"tests/{d.name}" for d in (REPO / "tests").iterdir()
                    if d.is_dir() and (d / "__init__.py").exists()
                    and f"tests/{d.name}" not in REAL_TIME_A)  # fmt: skip
    lanes = {
        "a": [*real_time, *REAL_TIME_A, *(f"--ignore={p}" for p in IN_B)],
        "b": [*real_time, *others, *IN_B],
    }
    logs = {name: REPO / f".pytest-real-time-{name}.log" for name in lanes}
    running = {}
    for name, args in lanes.items():
        with logs[name].open("w") as out:
            running[name] = subprocess.Popen(args, cwd=REPO, stdout=out,
                                             stderr=subprocess.STDOUT)  # fmt: skip
    try:
        virtual = subprocess.run([*pytest, "-m", "not integration"], cwd=REPO,
                                 preexec_fn=_lowest_priority).returncode  # fmt: skip
    finally:
        codes = {name: process.wait() for name, process in running.items()}
    for name in lanes:
        print(f"\n===== lane real-time {name} =====", flush=True)
        print(logs[name].read_text(errors="replace"), flush=True)
    print(f"lane virtual: exit {virtual}; " + "; ".join(
        f"lane real-time {n}: exit {c}" for n, c in codes.items()), flush=True)
    return 0 if virtual == 0 and not any(codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
