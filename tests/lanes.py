"""`make test`'s pytest run in lanes side by side.

The tests marked `integration` run on the wall clock: real processes, real MAVSDK, real
Zenoh (what only they can show; each with generous bounds and the shipped timeouts). The
5-agent demo flies first with no other real-time test beside it (`ALONE`); the others
mostly wait, so three real-time lanes run them next: A the directories in `REAL_TIME_A`,
C the long flights in `IN_C`, B everything else. Each directory (and each file of C)
keeps its own port range (tests/ports.py), and the demo flights never overlap, so two
lanes never reach for the same ports. Lane "virtual" runs everything else: unit tests, the
rehearsed flights on virtual time, the CPU-bound runs (a wheel built and installed,
sweeps, pages in a browser), none of which cares when it runs. It runs at the lowest
scheduling priority (nice 19), so that it takes only what the
real-time lanes leave: a real flight's processes are never kept waiting by it.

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
# First, alone among the real-time tests: the 5-agent demo (its agents run the shipped
# 0.2 s watchdog; no other flight beside it). Then lanes A, B and C side by side.
ALONE = ["tests/parity"]
REAL_TIME_A = ["tests/agent", "tests/cli", "tests/dashboard", "tests/fadar", "tests/ground",
               "tests/launch"]  # fmt: skip
# Lane C: the two long secured flights that would make B the long pole (each about
# 1.5 min); their files keep port ranges of their own (tests/ports.py).
IN_C = ["tests/security/test_revocation_flight.py", "tests/security/test_flood.py"]


def _lowest_priority() -> None:
    os.nice(LOWEST)


def _run(args: list[str], log: Path) -> int:
    with log.open("w") as out:
        return subprocess.run(args, cwd=REPO, stdout=out, stderr=subprocess.STDOUT).returncode


def _real_time(pytest: list[str], codes: dict[str, int]) -> None:
    """The real-time lanes: ALONE first, then A, B and C side by side."""
    real_time = [*pytest, "-m", "integration"]
    others = sorted(f"tests/{d.name}" for d in (REPO / "tests").iterdir()
                    if d.is_dir() and (d / "__init__.py").exists()
                    and f"tests/{d.name}" not in REAL_TIME_A + ALONE)  # fmt: skip
    codes["alone"] = _run([*real_time, *ALONE], REPO / ".pytest-real-time-alone.log")
    ignore_c = [f"--ignore={p}" for p in IN_C]
    lanes = {
        "a": [*real_time, *REAL_TIME_A],
        "b": [*real_time, *others, *ignore_c],
        "c": [*real_time, *IN_C],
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
