"""SIGINT and SIGTERM for the agent, taken on a thread of their own, and a shutdown deadline.

The event loop cannot be trusted to see a stop signal: a signal handler of asyncio runs on
the loop, and a loop stuck in a native call (a network put that does not return) never
runs it, so a SIGTERMed agent would sit there until its SIGKILL. So the agent blocks both
signals in every thread (`stop_signals_blocked()`, first thing in the process, before any
thread is started: threads inherit the mask) and `StopSignals` waits for them with
`sigwait` on its own daemon thread, which needs nothing from the loop:

- the first signal calls `on_stop(signal number)`: the agent's orderly shutdown (hold if
  it was commanding offboard, close MAVSDK and Zenoh, log `stop`, exit);
- a second signal, or `deadline` s (`SHUTDOWN_DEADLINE`) with the process still there,
  calls `on_late(why)`: the agent logs `shutdown_forced`, writes every thread's stack to
  stderr and ends the process at once (`os._exit(FORCED_EXIT)`). The vehicle is then the
  autopilot's, as after a SIGKILL (offboard-loss failsafe: hold).

Times are seconds of the host's monotonic clock (the deadline is a timeout of `sigtimedwait`).
"""

from __future__ import annotations

import asyncio
import contextlib
import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import NoReturn

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# s from the first stop signal to a forced exit: the orderly shutdown's slowest part is the
# hold command (at most 5 s); a supervisor's SIGKILL (ours: 8 s) comes later.
SHUTDOWN_DEADLINE = 7.0
FORCED_EXIT = 3  # the exit status of a shutdown that did not end by itself


@contextlib.contextmanager
def stop_signals_blocked() -> Iterator[None]:
    """Block SIGINT and SIGTERM in this thread, and so in every thread started from it,
    while inside; the mask as it was afterwards (a process that goes on, e.g. a test that
    ran the command in-process, must not pass a blocked SIGTERM on to its children). Enter
    it before anything starts a thread (numpy's BLAS, Zenoh, MAVSDK, asyncio's pool)."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def stop_signals_are_blocked() -> bool:
    """True if this thread blocks both stop signals (inside `stop_signals_blocked()`)."""
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    return all(sig in blocked for sig in STOP_SIGNALS)


def end_now(why: str, loop: asyncio.AbstractEventLoop) -> NoReturn:
    """End the process at once (`FORCED_EXIT`), after writing `why`, every thread's Python
    stack and every task of `loop` with its await point to stderr (from any thread)."""
    print(f"visswarm-fly agent: {why}; the threads' stacks:", file=sys.stderr, flush=True)
    faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
    with contextlib.suppress(Exception):  # read from another thread than the loop's: best effort
        for task in list(asyncio.all_tasks(loop)):
            task.print_stack(file=sys.stderr)
    sys.stderr.flush()
    os._exit(FORCED_EXIT)


class StopSignals:
    """Waits for SIGINT/SIGTERM on its own thread (see the module docstring)."""

    def __init__(
        self,
        on_stop: Callable[[int], None],
        on_late: Callable[[str], None],
        deadline: float = SHUTDOWN_DEADLINE,
    ) -> None:
        if not stop_signals_are_blocked():
            raise RuntimeError("stop_signals_blocked() first: sigwait would not get the signals")
        self.on_stop = on_stop  # called on this class's thread: hand over, never block
        self.on_late = on_late  # called on this class's thread: may end the process
        self.deadline = deadline
        self._thread = threading.Thread(target=self._run, name="stop-signals", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        first = signal.sigwait(STOP_SIGNALS)
        with contextlib.suppress(Exception):  # e.g. the loop already closed: we are ending
            self.on_stop(first)
        again = signal.sigtimedwait(STOP_SIGNALS, self.deadline)
        if again is not None:
            why = f"a second {signal.Signals(again.si_signo).name}"
        else:
            why = f"still running {self.deadline:g} s after {signal.Signals(first).name}"
        self.on_late(why)
