"""`make test`'s pytest run in two lanes side by side.

Lane "real-time" runs the tests marked `integration`: real processes, real MAVSDK, real
Zenoh, a real browser, on the wall clock (what only they can show; each with generous
bounds and the shipped timeouts). Lane "virtual" runs everything else: unit tests and the
rehearsed flights on virtual time, which only need CPU. The virtual lane runs at the lowest
scheduling priority (nice 19), so that it takes only what the real-time lane leaves: a
real flight's processes are never kept waiting by a test that does not care when it runs.
Every test keeps its own ports, swarm names and temporary directories, so the lanes never
share anything.

    python tests/lanes.py [PYTEST ARGS...]    # what `make test` runs; exit 1 if a lane failed

The real-time lane writes its output to .pytest-real-time.log and prints it when it ends.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LOWEST = 19  # nice


def _lowest_priority() -> None:
    os.nice(LOWEST)


def main(argv: list[str]) -> int:
    pytest = [sys.executable, "-m", "pytest", *argv]
    log = REPO / ".pytest-real-time.log"
    with log.open("w") as out:
        real_time = subprocess.Popen([*pytest, "-m", "integration"], cwd=REPO, stdout=out,
                                     stderr=subprocess.STDOUT)  # fmt: skip
        try:
            virtual = subprocess.run([*pytest, "-m", "not integration"], cwd=REPO,
                                     preexec_fn=_lowest_priority).returncode  # fmt: skip
        finally:
            real_time_code = real_time.wait()
    print("\n===== lane real-time (-m integration) =====", flush=True)
    print(log.read_text(errors="replace"), flush=True)
    print(f"lane virtual: exit {virtual}; lane real-time: exit {real_time_code}", flush=True)
    return 0 if virtual == 0 and real_time_code == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
