"""Virtual time for asyncio: one event loop per node (an agent, the ground station, the
vehicles), all on one clock that only the `World` moves. Nothing waits on the wall clock.

A `NodeLoop` is a selector event loop whose `time()` is the world's. The world runs its
nodes in lockstep, one thread: it picks the node whose next callback is due first (a ready
callback is due now; ties go to the node created first), moves the clock there, and runs
one iteration of that node's loop. So every `asyncio.sleep`, `asyncio.timeout`,
`call_later` and `call_at` runs as on a real loop, in the same order, only without the
waiting, and the same program gives the same interleaving every run.

Faults act on whole nodes, as on processes: `freeze(node, seconds)` does not run the
node for that long (SIGSTOP: its timers fall due meanwhile and run late, at once, when it
thaws); `kill(node)` never runs it again (SIGKILL: no `finally`, no shutdown).

No thread may feed a node's loop (`call_soon_threadsafe` from another thread is real I/O;
nothing would wait for it). `StuckWorld` says so when the world has nothing left to run
while something still waits.

Time starts at `start` (s, like `time.monotonic()`); `unix_epoch` is the unix time the
world's time 0 stands for (`VirtualClock.time`).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import heapq
import math
import selectors
from asyncio.base_events import _format_handle  # type: ignore[attr-defined]
from asyncio.log import logger
from collections.abc import Awaitable, Callable, Mapping
from contextvars import Context
from typing import TYPE_CHECKING, TypeVar, TypeVarTuple, Unpack

from visswarm_fly.rehearsal.loop_handles import AsyncioTimer, Handle, TimerHandle, heap_entry

if TYPE_CHECKING:
    from _typeshed import FileDescriptorLike

__all__ = ["NodeLoop", "StuckWorld", "VirtualClock", "World"]

# asyncio's own thresholds (base_events.py): when cancelled timers are swept out at once
_MIN_SCHEDULED_TIMER_HANDLES = 100
_MIN_CANCELLED_TIMER_HANDLES_FRACTION = 0.5

_T = TypeVar("_T")
_Ts = TypeVarTuple("_Ts")


class StuckWorld(RuntimeError):
    """Nothing is scheduled in any running node, yet the awaited end has not come."""


class _PollingSelector(selectors.BaseSelector):
    """A node loop's selector: it holds the loop's registrations (its self-pipe) but never
    waits or polls; the world decides when the node runs next."""

    def __init__(self) -> None:
        self._real = selectors.DefaultSelector()

    def register(
        self, fileobj: FileDescriptorLike, events: int, data: object = None
    ) -> selectors.SelectorKey:
        return self._real.register(fileobj, events, data)

    def unregister(self, fileobj: FileDescriptorLike) -> selectors.SelectorKey:
        return self._real.unregister(fileobj)

    def modify(
        self, fileobj: FileDescriptorLike, events: int, data: object = None
    ) -> selectors.SelectorKey:
        return self._real.modify(fileobj, events, data)

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        # Nothing outside the world feeds a node (no thread, no socket; the loop's
        # self-pipe is never written: `NodeLoop._write_to_self`), so there is nothing to poll.
        return []

    def get_key(self, fileobj: FileDescriptorLike) -> selectors.SelectorKey:
        return self._real.get_key(fileobj)

    def get_map(self) -> Mapping[FileDescriptorLike, selectors.SelectorKey]:
        return self._real.get_map()

    def close(self) -> None:
        self._real.close()


class NodeLoop(asyncio.SelectorEventLoop):
    """One node's event loop on the world's clock (see the module docstring)."""

    # `BaseEventLoop`'s own state, which this loop reads and keeps (its timers' heap holds
    # `heap_entry`s, not bare TimerHandles: loop_handles.py)
    _scheduled: list[tuple[float, float, AsyncioTimer]]  # (when, NaN, its TimerHandle)
    _timer_cancelled_count: int
    _ready: collections.deque[asyncio.Handle]
    _closed: bool
    _debug: bool
    _clock_resolution: float
    _current_handle: asyncio.Handle | None

    def __init__(self, world: World, name: str) -> None:
        self.world = world
        self.name = name
        self.frozen_until = -math.inf  # world time before which the node does not run
        self.dead = False
        self.index = -1  # its place in the world's nodes (`World.node`)
        super().__init__(_PollingSelector())

    def time(self) -> float:
        return self.world.now

    # Anything scheduled on this loop may move its next callback: the world looks again.
    # Outside debug mode each is `BaseEventLoop`'s own, without the calls between (every
    # message, timer and task step of a rehearsal goes through one of them).
    def call_soon(
        self,
        callback: Callable[[Unpack[_Ts]], object],
        *args: *_Ts,
        context: Context | None = None,
    ) -> asyncio.Handle:
        self.world.touched.add(self)
        if self._debug:
            return super().call_soon(callback, *args, context=context)
        if self._closed:
            raise RuntimeError("Event loop is closed")
        handle = Handle(callback, args, self, context)
        self._ready.append(handle)
        return handle

    def call_soon_threadsafe(
        self,
        callback: Callable[[Unpack[_Ts]], object],
        *args: *_Ts,
        context: Context | None = None,
    ) -> asyncio.Handle:
        if self._debug:
            self.world.touched.add(self)
            return super().call_soon_threadsafe(callback, *args, context=context)
        return self.call_soon(callback, *args, context=context)  # nothing to wake

    def call_later(
        self,
        delay: float,
        callback: Callable[[Unpack[_Ts]], object],
        *args: *_Ts,
        context: Context | None = None,
    ) -> asyncio.TimerHandle:
        if delay is None or self._debug:
            return super().call_later(delay, callback, *args, context=context)
        return self.call_at(self.world.now + delay, callback, *args, context=context)

    def call_at(
        self,
        when: float,
        callback: Callable[[Unpack[_Ts]], object],
        *args: *_Ts,
        context: Context | None = None,
    ) -> asyncio.TimerHandle:
        self.world.touched.add(self)
        if when is None:
            raise TypeError("when cannot be None")
        if self._closed:
            raise RuntimeError("Event loop is closed")
        timer: AsyncioTimer
        if self._debug:
            self._check_thread()  # type: ignore[attr-defined]
            self._check_callback(callback, "call_at")  # type: ignore[attr-defined]
            timer = AsyncioTimer(when, callback, args, self, context)
            if timer._source_traceback:
                del timer._source_traceback[-1]
        else:
            timer = TimerHandle(when, callback, args, self, context)
        heapq.heappush(self._scheduled, heap_entry(timer))
        timer._scheduled = True
        return timer

    def _write_to_self(self) -> None:
        """No other thread feeds this loop: nothing to wake (`call_soon_threadsafe` from
        the loop's own thread is then just `call_soon`)."""

    def next_due(self) -> float:
        """World time of this node's next callback (inf: none; now: one is ready)."""
        if self.dead:
            return math.inf
        if self._ready:
            due = self.world.now
        else:
            scheduled = self._scheduled
            while scheduled and scheduled[0][2]._cancelled:
                heapq.heappop(scheduled)[2]._scheduled = False
                self._timer_cancelled_count -= 1
            due = scheduled[0][0] if scheduled else math.inf
        frozen_until = self.frozen_until  # max(due, frozen_until), without the call
        return frozen_until if frozen_until > due else due

    def step(self) -> None:
        """One iteration of this loop at the world's time, as the running loop."""
        asyncio.events._set_running_loop(self)
        try:
            self._run_once()
        finally:
            asyncio.events._set_running_loop(None)

    def _run_once(self) -> None:
        """`BaseEventLoop._run_once` on the heap entries (`heap_entry`) and without its I/O poll
        (the selector never has anything: `_PollingSelector`): drop cancelled timers, move
        the due ones (up to the world's time plus the clock's resolution) to the ready
        queue, run the callbacks ready now."""
        scheduled = self._scheduled
        timer: AsyncioTimer | None
        handle: asyncio.Handle | None
        count = len(scheduled)
        if count > _MIN_SCHEDULED_TIMER_HANDLES and (
            self._timer_cancelled_count / count > _MIN_CANCELLED_TIMER_HANDLES_FRACTION
        ):
            kept = []
            for entry in scheduled:
                if entry[2]._cancelled:
                    entry[2]._scheduled = False
                else:
                    kept.append(entry)
            heapq.heapify(kept)
            self._scheduled = scheduled = kept
            self._timer_cancelled_count = 0
        else:
            while scheduled and scheduled[0][2]._cancelled:
                self._timer_cancelled_count -= 1
                heapq.heappop(scheduled)[2]._scheduled = False
        ready = self._ready
        end_time = self.world.now + self._clock_resolution
        while scheduled and not scheduled[0][0] >= end_time:
            timer = heapq.heappop(scheduled)[2]
            timer._scheduled = False
            ready.append(timer)
        debug = self._debug
        for _ in range(len(ready)):
            handle = ready.popleft()
            if handle._cancelled:
                continue
            if not debug:
                handle._run()
                continue
            try:  # asyncio's slow-callback report (on virtual time no callback takes any)
                self._current_handle = handle
                t0 = self.time()
                handle._run()
                dt = self.time() - t0
                if dt >= self.slow_callback_duration:
                    logger.warning("Executing %s took %.3f seconds", _format_handle(handle), dt)
            finally:
                self._current_handle = None
        handle = timer = None  # no cycle through the last handle when a callback raised


class World:
    """The nodes and their one clock; `run()` steps them in lockstep."""

    def __init__(self, start: float = 0.0, unix_epoch: float = 1.8e9) -> None:
        self.now = float(start)
        self.unix_epoch = float(unix_epoch)
        self.nodes: list[NodeLoop] = []
        self.touched: set[NodeLoop] = set()  # nodes whose next callback may have moved
        self.clock = VirtualClock(self)

    def node(self, name: str) -> NodeLoop:
        loop = NodeLoop(self, name)
        loop.index = len(self.nodes)
        self.nodes.append(loop)
        return loop

    def freeze(self, node: NodeLoop, seconds: float) -> None:
        node.frozen_until = max(node.frozen_until, self.now + seconds)
        self.touched.add(node)

    def kill(self, node: NodeLoop) -> None:
        node.dead = True
        self.touched.add(node)

    def run(self, until: float | None = None, done: Callable[[], bool] | None = None) -> None:
        """Run every node until world time `until` (s) or until `done()` is true.

        Raises `StuckWorld` when no node has anything left to run before either.

        The node run next is the first of those whose next callback is due first, as
        `next_due()` said when it was last looked at (after anything was scheduled on it
        and after each of its steps). A node stays the running loop from one of its steps
        to the next (asyncio's running loop is set when another node runs, and unset when
        `run` returns)."""
        nodes = self.nodes
        dues: list[float] = []  # node index -> its next callback's time
        self.touched = touched = set(nodes)
        set_running_loop = asyncio.events._set_running_loop
        running: NodeLoop | None = None
        inf, isinf = math.inf, math.isinf
        end = inf if until is None else until
        try:
            while done is None or not done():
                if len(dues) != len(nodes):  # a node was added (a restarted agent)
                    dues += [inf] * (len(nodes) - len(dues))
                    touched.update(nodes)
                for node in touched:
                    dues[node.index] = node.next_due()
                touched.clear()
                due = min(dues) if dues else inf
                if due > end:
                    self.now = max(self.now, end)
                    return
                if isinf(due):
                    raise StuckWorld("no node has anything scheduled: the rehearsal is stuck")
                if due > self.now:
                    self.now = due
                node = nodes[dues.index(due)]
                if node is not running:
                    set_running_loop(node)
                    running = node
                node._run_once()
                touched.add(node)
        finally:
            if running is not None:
                set_running_loop(None)

    def run_until_complete(self, node: NodeLoop, awaitable: Awaitable[_T]) -> _T:
        """Run the world until `awaitable`, a task on `node`, is done; its result."""
        task = asyncio.ensure_future(awaitable, loop=node)
        self.run(done=task.done)
        return task.result()

    def close(self) -> None:
        """Cancel what still runs on the living nodes (their `finally` blocks run, at the
        world's time), then close every loop; a dead node's tasks just stop."""
        for node in self.nodes:
            if node.is_closed():
                continue
            tasks = asyncio.all_tasks(node)
            if node.dead:  # SIGKILLed: its code never runs again; end its coroutines quietly
                for task in tasks:
                    task._log_destroy_pending = False  # type: ignore[attr-defined]
                    with contextlib.suppress(BaseException):
                        task.get_coro().close()
            else:
                for task in tasks:
                    task.cancel()
                for _ in range(1000):
                    if not node._ready:
                        break
                    node.step()
            node.close()


class VirtualClock:
    """The clock port on a `World`: `monotonic()` is the world's time (s), `time()` the
    virtual unix time (s), as `time.monotonic` and `time.time` are on a real machine."""

    def __init__(self, world: World) -> None:
        self._world = world

    def monotonic(self) -> float:
        return self._world.now

    def time(self) -> float:
        return self._world.unix_epoch + self._world.now
