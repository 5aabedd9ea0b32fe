"""`make test`'s pytest run in lanes side by side.

The tests marked `integration` run on the wall clock: real processes, real MAVSDK, real
Zenoh (what only they can show; each with generous bounds and the shipped timeouts). The
5-agent demo and the 60 s flood fly first, one after the other, with no other real-time
test beside them (`ALONE`); the others mostly wait, so three real-time lanes run them
next: A and C the directories and files named in `LANE_A` and `LANE_C`, B every other one.
Each directory (and each file moved out of its directory's lane) keeps its own port range
(tests/ports.py), and the demo flights never overlap, so two lanes never reach for the
same ports. Lane "virtual" runs everything else: unit tests, the
rehearsed flights on virtual time, the CPU-bound runs (a wheel built and installed,
sweeps, pages in a browser), none of which cares when it runs. It runs at the lowest
scheduling priority (nice 19), so that it takes only what the real-time lanes leave: a
real flight's processes are never kept waiting by it.

    python tests/lanes.py [PYTEST ARGS...]    # what `make test` runs; exit 1 if a lane failed

The real-time lanes write their output to .pytest-real-time-{alone,a,b,c}.log, printed at
the end.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOWEST = 19  # nice
# First, alone among the real-time tests and one after the other: the 5-agent demo (its
# agents run the shipped 0.2 s watchdog; no other flight beside it) and the 60 s flood
# (a compromised agent's flood saturates a 2-core machine: it would stall any flight
# beside it). Then three lanes side by side: A and C as named here, B every other test.
ALONE = ["tests/parity", "tests/security/test_flood.py"]
LANE_A = ["tests/agent", "tests/cli", "tests/dashboard", "tests/launch", "tests/fadar",
          "tests/sim", "tests/ground/test_flight.py"]
LANE_C = ["tests/security/test_attacks.py", "tests/security/test_revocation_flight.py",
          "tests/sitl"]


def _lowest_priority() -> None:
    os.nice(LOWEST)


def _run(args: list[str], log: Path) -> int:
    with log.open("w") as out:
        return subprocess.run(args, cwd=REPO, stdout=out, stderr=subprocess.STDOUT).returncode


def _real_time(pytest: list[str], codes: dict[str, int]) -> None:
    """The real-time lanes: ALONE first, then A, B and C side by side."""
    real_time = [*pytest, "-m", "integration"]
    named = ALONE + LANE_A + LANE_C
    lane_b = sorted(f"tests/{d.name}" for d in (REPO / "tests").iterdir()
                    if d.is_dir() and (d / "__init__.py").exists()
                    and f"tests/{d.name}" not in named)  # fmt: skip
    ignored = [f"--ignore={p}" for p in named]
    codes["alone"] = _run([*real_time, *ALONE], REPO / ".pytest-real-time-alone.log")
    lanes = {
        "a": [*real_time, *LANE_A],
        "b": [*real_time, *lane_b, *ignored],
        "c": [*real_time, *LANE_C],
    }
    threads = [threading.Thread(target=lambda n=name, a=args: codes.__setitem__(
        n, _run(a, REPO / f".pytest-real-time-{n}.log"))) for name, args in lanes.items()]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()


def main(argv: list[str]) -> int:
    pytest = [sys.executable, "-m", "pytest", *argv]
    codes: dict[str, int] = {}
    real_time = threading.Thread(target=_real_time, args=(pytest, codes))
    real_time.start()
    try:
        virtual = subprocess.run([*pytest, "-m", "not integration"], cwd=REPO,
                                 preexec_fn=_lowest_priority).returncode  # fmt: skip
    finally:
        real_time.join()
    for name in ("alone", "a", "b", "c"):
        print(f"\n===== lane real-time {name} =====", flush=True)
        log = REPO / f".pytest-real-time-{name}.log"
        print(log.read_text(errors="replace") if log.exists() else "(not run)", flush=True)
    print(f"lane virtual: exit {virtual}; " + "; ".join(
        f"lane real-time {n}: exit {c}" for n, c in codes.items()), flush=True)
    return 0 if virtual == 0 and len(codes) == 4 and not any(codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
