"""Ctrl-C during a run: a request to stop, taken at the next control tick boundary.

A KeyboardInterrupt raised wherever the signal lands could cut a tick in half: its
trajectory rows written but not its metrics row, or the summary's duration one tick short
of the file. Inside `StopRequest` (a `with` block, main thread only) the first SIGINT only
sets `requested`; the runner looks at it once per tick and ends the run there, writing what
was simulated. A second SIGINT raises KeyboardInterrupt as usual (someone insists). Off the
main thread signals cannot be caught: nothing is installed and Ctrl-C raises as usual.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from types import FrameType


class StopRequest:
    """`with StopRequest() as stop: ... if stop.requested: ...`; restores the old handler."""

    def __init__(self) -> None:
        self.requested = False
        # the handler before ours, as `signal.signal` gives it back (an int: SIG_DFL, SIG_IGN)
        self._previous: Callable[[int, FrameType | None], object] | int | None = None
        self._installed = False

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def __exit__(self, *exc: object) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)
            self._installed = False
