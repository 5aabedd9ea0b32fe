"""Running `visswarm-fly` in-process: exit status, stdout and stderr of one invocation.

`cli.main` is called with argv as the console script would be; argparse's SystemExit is
caught; a SIGALRM timer turns a hang into a failure instead of a stuck test run.
"""

from __future__ import annotations

import contextlib
import io
import signal
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from types import FrameType

from visswarm_fly.cli import main


class Hang(Exception):
    """An invocation that did not finish within its time bound."""


@dataclass(frozen=True)
class Outcome:
    code: int
    out: str
    err: str
    seconds: float

    @property
    def err_lines(self) -> list[str]:
        return self.err.splitlines()


@contextlib.contextmanager
def time_bound(seconds: float) -> Iterator[None]:
    """Raise Hang in the block after `seconds`; an outer SIGALRM timer (pytest-timeout's
    signal method) is put back afterwards with what was left of it."""

    def on_alarm(signum: int, frame: FrameType | None) -> None:
        raise Hang(f"still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    start = time.monotonic()
    outer, _ = signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if outer > 0:
            signal.setitimer(signal.ITIMER_REAL, max(outer - (time.monotonic() - start), 0.01))


def invoke(argv: Sequence[str], timeout: float = 60.0) -> Outcome:
    """Run `visswarm-fly ARGV` in this process; a traceback propagates (the test fails)."""
    out, err = io.StringIO(), io.StringIO()
    start = time.monotonic()
    with time_bound(timeout), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else 1
    return Outcome(int(code), out.getvalue(), err.getvalue(), time.monotonic() - start)


MAX_LINE = 300  # characters of the one error line


def assert_refused(outcome: Outcome, argv: Sequence[str]) -> str:
    """Exit 2, exactly one short line on stderr, no traceback; returns that line."""
    assert outcome.code == 2, (argv, outcome)
    assert "Traceback" not in outcome.err, (argv, outcome.err)
    lines = outcome.err_lines
    assert len(lines) == 1, (argv, lines)
    assert len(lines[0]) <= MAX_LINE, (argv, lines[0])
    return lines[0]
