"""`make test`'s pytest run in two lanes side by side, to keep the suite within CI's budget.

The suite is mostly real-time flights that wait (SITL stubs, agents, ground stations on
loopback): one lane alone keeps a 2-core machine about a quarter busy (a whole sequential
run: ~31 min of wall time for ~17 min of CPU). Lane "flights" runs the fault-injection and
parity flights (tests/faults, tests/parity; one flight at a time, each on its own ports),
lane "rest" everything else, at the same time; every test keeps its own ports,
swarm names and temporary directories, so the lanes never share anything.

    python tests/lanes.py [PYTEST ARGS...]    # what `make test` runs; exit 1 if a lane failed

The flights lane writes its output to .pytest-flights.log and prints it when it ends.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FLIGHTS = ["tests/faults", "tests/parity"]


def main(argv: list[str]) -> int:
    pytest = [sys.executable, "-m", "pytest", *argv]
    log = REPO / ".pytest-flights.log"
    with log.open("w") as out:
        # One flight at a time in this lane (each module flies two at once when alone):
        # with the other lane's own flights, never more than two at once on the machine.
        env = {**os.environ, "VISSWARM_FAULT_FLIGHTS": "1", "VISSWARM_PARITY_FLIGHTS": "1"}
        flights = subprocess.Popen([*pytest, *FLIGHTS], cwd=REPO, stdout=out,
                                   stderr=subprocess.STDOUT, env=env)  # fmt: skip
        try:
            ignore = [f"--ignore={path}" for path in FLIGHTS]
            rest = subprocess.run([*pytest, *ignore], cwd=REPO).returncode
        finally:
            flights_code = flights.wait()
    print(f"\n===== lane flights ({' '.join(FLIGHTS)}) =====", flush=True)
    print(log.read_text(errors="replace"), flush=True)
    print(f"lane rest: exit {rest}; lane flights: exit {flights_code}", flush=True)
    return 0 if rest == 0 and flights_code == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
