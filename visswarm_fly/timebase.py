"""The clock port: where the flight stack reads time.

`Clock.monotonic()` (s, for intervals and timeouts) and `Clock.time()` (unix s, for
stamps). `SYSTEM_CLOCK` reads the machine's clocks; a rehearsal passes the world's virtual
clock (`rehearsal.virtual_loop.VirtualClock`), so the same code runs on virtual time.
`run_blocking` is the other half of the port: how a blocking call (a MAVSDK or Zenoh call
that waits) is run from the event loop: on a thread for real, inline in a rehearsal.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from typing import Protocol, TypeVar, TypeVarTuple

T = TypeVar("T")
Ts = TypeVarTuple("Ts")


class Clock(Protocol):
    def monotonic(self) -> float: ...

    def time(self) -> float: ...


class SystemClock:
    """The machine's clocks."""

    def monotonic(self) -> float:
        return time.monotonic()

    def time(self) -> float:
        return time.time()


SYSTEM_CLOCK = SystemClock()

class BlockingRunner(Protocol):
    """How a blocking call is run: `await run(fn, *args)` gives `fn(*args)`."""

    def __call__(self, fn: Callable[[*Ts], T], /, *args: *Ts) -> Awaitable[T]: ...


async def on_a_thread(fn: Callable[[*Ts], T], *args: *Ts) -> T:
    """Run a blocking call on a worker thread (asyncio.to_thread)."""
    return await asyncio.to_thread(fn, *args)


async def inline(fn: Callable[[*Ts], T], *args: *Ts) -> T:
    """Run a call that answers at once (a rehearsal's in-memory ports) on the loop."""
    return fn(*args)


__all__ = ["SYSTEM_CLOCK", "BlockingRunner", "Clock", "SystemClock", "inline", "on_a_thread"]
