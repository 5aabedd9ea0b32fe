"""The callback handles of a node loop (virtual_loop.py): asyncio's `Handle` and
`TimerHandle` as a node loop makes them outside debug mode, and the entries of its heap of
timers (`heap_entry`). `AsyncioTimer` is asyncio's own TimerHandle, typed with the private
state the node loop reads and sets (its slots: `_when`, s of world time, `_scheduled`,
`_source_traceback`), which the stubs do not declare.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from contextvars import Context, copy_context
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import traceback

    class AsyncioTimer(asyncio.TimerHandle):
        """asyncio's TimerHandle with its private state (see the module docstring)."""

        _when: float
        _scheduled: bool
        _source_traceback: traceback.StackSummary | None

else:
    AsyncioTimer = asyncio.TimerHandle

__all__ = ["AsyncioTimer", "Handle", "TimerHandle", "heap_entry"]

_NAN = math.nan  # `-_NAN`: a new NaN object (`heap_entry`)


class Handle(asyncio.Handle):
    """asyncio's Handle, as a node loop makes it outside debug mode: the same object without
    `__init__` asking the loop whether it debugs (no source traceback: None)."""

    __slots__ = ()

    def __init__(
        self,
        callback: Callable[..., object],
        args: tuple[object, ...],
        loop: asyncio.AbstractEventLoop,
        context: Context | None,
    ) -> None:
        self._context = copy_context() if context is None else context
        self._loop = loop
        self._callback = callback
        self._args = args
        self._cancelled = False
        self._repr = None
        self._source_traceback = None


class TimerHandle(AsyncioTimer):
    """asyncio's TimerHandle, as a node loop makes it outside debug mode (see `Handle`)."""

    __slots__ = ()

    def __init__(
        self,
        when: float,
        callback: Callable[..., object],
        args: tuple[object, ...],
        loop: asyncio.AbstractEventLoop,
        context: Context | None,
    ) -> None:
        self._context = copy_context() if context is None else context
        self._loop = loop
        self._callback = callback
        self._args = args
        self._cancelled = False
        self._repr = None
        self._source_traceback = None
        self._when = when
        self._scheduled = False


def heap_entry(timer: AsyncioTimer) -> tuple[float, float, AsyncioTimer]:
    """`timer`'s entry in its loop's heap of timers: (when, a NaN of its own, timer).

    Heapq compares entries (in C) as asyncio's heap compares TimerHandles: by their time
    alone, equal times being neither less than the other (a NaN is neither equal to nor
    less than another NaN: a tie never reaches the handles). So the heap keeps asyncio's
    order of timers due at the same time, without a Python `__lt__` per comparison."""
    return (timer._when, -_NAN, timer)
