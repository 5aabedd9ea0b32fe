"""Child processes that never outlive the demo.

Each child runs in its own process group (so a terminal's Ctrl-C reaches only the demo,
which decides the order of shutdown) with its output in a log file, and is told to
terminate if the demo itself dies (Linux `PR_SET_PDEATHSIG`, even on SIGKILL). `stop_all` sends
SIGTERM to every group, waits, asks what is left for its stacks (SIGUSR2, into its log),
then SIGKILLs it; it is registered with `atexit` and is safe to call more than once.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

STACKS_WAIT = 1.0  # s a hung child gets to write its stacks (SIGUSR2) before its SIGKILL


def keep_priority() -> None:
    """In a child that has just started a session of its own (`start_new_session`): its
    session at the priority it inherited. Linux's autogroup scheduler shares the CPU between
    sessions first, and a new session starts at nice 0 whatever the parent's nice, so without
    this `nice -n 10 visswarm-fly demo` would run its flight at normal priority (Linux only;
    where there is no autogroup the inherited nice already holds)."""
    with contextlib.suppress(OSError):
        Path("/proc/self/autogroup").write_text(f"{os.getpriority(os.PRIO_PROCESS, 0)}\n")


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM it if the demo dies, even by SIGKILL (Linux), and
    its new session at its inherited priority (`keep_priority`)."""
    keep_priority()
    if sys.platform.startswith("linux"):
        import ctypes

        pr_set_pdeathsig = 1
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


@dataclass
class Child:
    name: str
    process: subprocess.Popen[bytes]
    log: IO[bytes]

    @property
    def running(self) -> bool:
        return self.process.poll() is None


@dataclass
class ProcessGroup:
    """The demo's children, stopped in reverse start order."""

    log_dir: Path
    children: list[Child] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        atexit.register(self.stop_all)

    def start(self, name: str, argv: Sequence[str], env: dict[str, str] | None = None) -> Child:
        """Start `visswarm-fly argv...` (this interpreter) with its output in `<name>.log`."""
        log = open(self.log_dir / f"{name}.log", "wb")  # noqa: SIM115 (closed in stop_all)
        command = [sys.executable, "-m", "visswarm_fly.cli", *argv]
        log.write((" ".join(command) + "\n").encode())
        log.flush()
        process = subprocess.Popen(
            command,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # its own process group: we deliver every signal
            preexec_fn=_die_with_parent,
            env={**os.environ, **(env or {})},
        )
        child = Child(name, process, log)
        self.children.append(child)
        return child

    def signal(self, child: Child, sig: int) -> None:
        if child.running:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(child.process.pid, sig)

    def stop(self, children: Sequence[Child], grace: float = 8.0) -> None:
        """SIGTERM each, wait up to `grace` s in total, SIGKILL the rest and reap them. A
        child still there after `grace` first gets SIGUSR2 (it writes its threads' stacks
        into its log: why it did not stop) and `STACKS_WAIT` s to do so."""
        for child in children:
            self.signal(child, signal.SIGTERM)
        deadline = time.monotonic() + grace
        for child in children:
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.process.wait(max(0.0, deadline - time.monotonic()))
        hung = [child for child in children if child.running]
        for child in hung:
            self.signal(child, signal.SIGUSR2)
        if hung:
            time.sleep(STACKS_WAIT)
        for child in children:
            if child.running:
                self.signal(child, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.process.wait(5.0)
            # Grandchildren left in the group (none expected) go too.
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(child.process.pid, signal.SIGKILL)
            child.log.close()

    def stop_all(self) -> None:
        self.stop(list(reversed(self.children)))
        self.children.clear()
