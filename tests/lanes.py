"""`make test`'s pytest run in lanes side by side.

The tests marked `integration` run on the wall clock: real processes, real MAVSDK, real
Zenoh (what only they can show; each with generous bounds and the shipped timeouts). The
5-agent demo and the 60 s flood fly first, one after the other, with no other real-time
test beside them (`ALONE`); the others mostly wait, so four real-time lanes run them
next: A, C and D the directories and files named in `LANE_A`, `LANE_C` and `LANE_D`, B
every other one (each lane's log ends with its slowest tests: what to move when one
lane grows longer than the others).
Each directory (and each file moved out of its directory's lane) keeps its own port range
(tests/ports.py), and the demo flights never overlap, so two lanes never reach for the
same ports. Two virtual lanes run everything else, side by side: `VIRTUAL_1` (the
rehearsed flights on virtual time, and the mission mutants) and every other test (unit
tests, the CPU-bound runs: a wheel built and installed, sweeps, pages in a browser), none
of which cares when it runs.

Priorities. Linux's autogroup scheduler shares the CPU between sessions first, then
between a session's processes by their nice; a new session starts at nice 0. So each lane
is a session of its own at its nice (set on the session, /proc/self/autogroup, and on the
process), and the processes a flight starts in sessions of their own (the launcher's,
`launch.processes.keep_priority`) carry their lane's nice into them. Where this process may
raise priorities (root, or CAP_SYS_NICE) the real-time lanes run at nice `RAISED` and the
virtual ones at `VIRTUAL`: a flight's processes come first, then the virtual lanes, then
the machine's other work at its default nice 0 (at nice 0, beside two busy loops in
sessions of their own, the virtual lanes would get half the machine). Elsewhere the
real-time lanes run at 0 and the virtual ones at `LOWEST`: they take only what the others
leave (beside other busy work, little).

    python tests/lanes.py [PYTEST ARGS...]    # what `make test` runs; exit 1 if a lane failed

Each lane writes its output to .pytest-{lane}.log, printed at the end, and its temporary
files (the flights' run directories and logs) to .pytest-tmp/{lane}/.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RAISED = -15  # nice of the real-time lanes, where allowed (weight 29154 against 0's 1024)
VIRTUAL = -5  # nice of the virtual lanes, where allowed (3121: the real-time lanes' tenth)
LOWEST = 19  # nice of the virtual lanes where the real-time ones cannot be raised
# First, alone among the real-time tests and one after the other: the 5-agent demo (its
# agents run the shipped 0.2 s watchdog; no other flight beside it) and the 60 s flood
# (a compromised agent's flood saturates a 2-core machine: it would stall any flight
# beside it). Then four lanes side by side: A, C and D as named here, B every other test.
ALONE = ["tests/parity", "tests/security/test_flood.py"]
LANE_A = ["tests/agent", "tests/cli", "tests/launch", "tests/fadar", "tests/sim",
          "tests/ground/test_flight.py"]
LANE_C = ["tests/sitl", "tests/net"]
LANE_D = ["tests/security/test_attacks.py", "tests/security/test_revocation_flight.py",
          "tests/dashboard"]
# About half the virtual tests' CPU time (the rehearsed flights, and the mission mutants
# beside them: the other lane has the wheel, the doc commands and the pages).
VIRTUAL_1 = ["tests/rehearsal", "tests/mission/test_mutants.py"]

_running: list[subprocess.Popen[bytes]] = []
_lock = threading.Lock()


def may_raise_priority() -> bool:
    """Whether this process may lower a nice value (raise a priority): try it, undo it."""
    now = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, now - 1)
    except PermissionError:
        return False
    os.setpriority(os.PRIO_PROCESS, 0, now)
    return True


def _at_nice(nice: int) -> Callable[[], None]:
    """A child's set-up (after `start_new_session`): its session and itself at `nice`."""

    def apply() -> None:
        with contextlib.suppress(OSError):  # no autogroup here: the process's nice will do
            Path("/proc/self/autogroup").write_text(f"{nice}\n")
        os.setpriority(os.PRIO_PROCESS, 0, nice)

    return apply


def _run(args: list[str], name: str, nice: int) -> int:
    # Its temporary files in a directory of its own, kept until the next run: pytest's
    # default one is shared by every pytest run of the user and keeps only the last three.
    (REPO / ".pytest-tmp").mkdir(exist_ok=True)
    args = [*args, f"--basetemp={REPO / '.pytest-tmp' / name}"]
    with (REPO / f".pytest-{name}.log").open("w") as out:
        child = subprocess.Popen(args, cwd=REPO, stdout=out, stderr=subprocess.STDOUT,
                                 start_new_session=True, preexec_fn=_at_nice(nice))
        with _lock:
            _running.append(child)
        return child.wait()


def _side_by_side(lanes: dict[str, list[str]], nice: int, codes: dict[str, int]) -> None:
    threads = [threading.Thread(target=lambda n=name, a=args: codes.__setitem__(
        n, _run(a, n, nice))) for name, args in lanes.items()]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()


def _real_time(pytest: list[str], nice: int, codes: dict[str, int]) -> None:
    """The real-time lanes: ALONE first, then A, B, C and D side by side."""
    real_time = [*pytest, "-m", "integration"]
    named = ALONE + LANE_A + LANE_C + LANE_D
    lane_b = sorted(f"tests/{d.name}" for d in (REPO / "tests").iterdir()
                    if d.is_dir() and (d / "__init__.py").exists()
                    and f"tests/{d.name}" not in named)
    ignored = [f"--ignore={p}" for p in named]
    codes["real-time-alone"] = _run([*real_time, *ALONE], "real-time-alone", nice)
    _side_by_side({
        "real-time-a": [*real_time, *LANE_A],
        "real-time-b": [*real_time, *lane_b, *ignored],
        "real-time-c": [*real_time, *LANE_C],
        "real-time-d": [*real_time, *LANE_D],
    }, nice, codes)


def _virtual(pytest: list[str], nice: int, codes: dict[str, int]) -> None:
    """The virtual lanes, side by side: VIRTUAL_1 and every other test."""
    virtual = [*pytest, "-m", "not integration"]
    _side_by_side({
        "virtual-1": [*virtual, *VIRTUAL_1],
        "virtual-2": [*virtual, *(f"--ignore={p}" for p in VIRTUAL_1)],
    }, nice, codes)


def main(argv: list[str]) -> int:
    # Each lane's log ends with its slowest tests (where the suite's time goes).
    pytest = [sys.executable, "-m", "pytest", "--durations=12", *argv]
    raised = may_raise_priority()
    real_time_nice, virtual_nice = (RAISED, VIRTUAL) if raised else (0, LOWEST)
    print(f"lanes: real-time at nice {real_time_nice}, virtual at nice {virtual_nice}"
          + ("" if raised else " (this user may not raise a priority)"), flush=True)
    codes: dict[str, int] = {}
    parts = [threading.Thread(target=_real_time, args=(pytest, real_time_nice, codes)),
             threading.Thread(target=_virtual, args=(pytest, virtual_nice, codes))]
    for part in parts:
        part.start()
    try:
        for part in parts:
            part.join()
    except KeyboardInterrupt:  # the lanes are sessions of their own: Ctrl-C reaches them here
        with _lock:
            for child in _running:
                if child.poll() is None:
                    os.killpg(child.pid, signal.SIGINT)
        for part in parts:
            part.join()
    names = ["virtual-1", "virtual-2", "real-time-alone", "real-time-a", "real-time-b",
             "real-time-c", "real-time-d"]
    for name in names:
        print(f"\n===== lane {name} =====", flush=True)
        log = REPO / f".pytest-{name}.log"
        print(log.read_text(errors="replace") if log.exists() else "(not run)", flush=True)
    print("; ".join(f"lane {n}: exit {codes.get(n, '(not run)')}" for n in names), flush=True)
    return 0 if len(codes) == len(names) and not any(codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
