"""An asyncio event loop on virtual time: nothing waits on the wall clock.

`VirtualTimeLoop.time()` is a number the loop itself advances: when no callback is ready,
instead of sleeping until the next timer it jumps to that timer's time. Every
`asyncio.sleep`, `asyncio.timeout`, `call_later` and `call_at` therefore runs as on a real
loop, in the same order, only without the waiting. One thread, first-in first-out: the same
program gives the same interleaving every run (no thread may feed this loop; a callback
from another thread, `call_soon_threadsafe` from a thread, is real I/O and breaks that).

Time starts at `start` (s, like `time.monotonic()`); `unix_epoch` is the unix time the
loop's time 0 stands for (the virtual wall clock, `VirtualClock.time`).
"""

from __future__ import annotations

import asyncio
import selectors
from collections.abc import Mapping
from typing import Any

__all__ = ["StuckLoop", "VirtualClock", "VirtualTimeLoop"]


class StuckLoop(RuntimeError):
    """Nothing is scheduled and nothing is ready: the program waits for something that
    can only come from outside (a thread, a socket), which a rehearsal does not have."""


class _VirtualSelector(selectors.BaseSelector):
    """The loop's selector: real file descriptors are polled without waiting; a wait for
    a timer advances the loop's virtual time instead."""

    def __init__(self, loop: VirtualTimeLoop) -> None:
        self._real = selectors.DefaultSelector()
        self._loop = loop

    def register(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._real.register(fileobj, events, data)

    def unregister(self, fileobj: Any) -> selectors.SelectorKey:
        return self._real.unregister(fileobj)

    def modify(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._real.modify(fileobj, events, data)

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        ready = self._real.select(0)
        if ready or timeout == 0:
            return ready
        if timeout is None:
            raise StuckLoop("nothing scheduled and nothing ready: the rehearsal is stuck")
        self._loop.advance(timeout)
        return []

    def get_key(self, fileobj: Any) -> selectors.SelectorKey:
        return self._real.get_key(fileobj)

    def get_map(self) -> Mapping[Any, selectors.SelectorKey]:
        return self._real.get_map()

    def close(self) -> None:
        self._real.close()


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """A selector event loop whose clock is virtual (see the module docstring)."""

    def __init__(self, start: float = 0.0, unix_epoch: float = 1.8e9) -> None:
        self._now = float(start)
        self.unix_epoch = float(unix_epoch)
        super().__init__(_VirtualSelector(self))

    def time(self) -> float:
        return self._now

    def advance(self, seconds: float) -> None:
        """Move virtual time on by `seconds` (never back)."""
        if seconds > 0.0:
            self._now += seconds

    @property
    def clock(self) -> VirtualClock:
        return VirtualClock(self)


class VirtualClock:
    """The clock port on a `VirtualTimeLoop`: `monotonic()` is the loop's time (s), `time()`
    the virtual unix time (s), as `time.monotonic` and `time.time` are on a real machine."""

    def __init__(self, loop: VirtualTimeLoop) -> None:
        self._loop = loop

    def monotonic(self) -> float:
        return self._loop.time()

    def time(self) -> float:
        return self._loop.unix_epoch + self._loop.time()
