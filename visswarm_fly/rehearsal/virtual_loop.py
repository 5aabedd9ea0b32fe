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
import contextlib
import heapq
import math
import selectors
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["NodeLoop", "StuckWorld", "VirtualClock", "World"]


class StuckWorld(RuntimeError):
    """Nothing is scheduled in any running node, yet the awaited end has not come."""


class _PollingSelector(selectors.BaseSelector):
    """A node loop's selector: it holds the loop's registrations (its self-pipe) but never
    waits or polls; the world decides when the node runs next."""

    def __init__(self) -> None:
        self._real = selectors.DefaultSelector()

    def register(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._real.register(fileobj, events, data)

    def unregister(self, fileobj: Any) -> selectors.SelectorKey:
        return self._real.unregister(fileobj)

    def modify(self, fileobj: Any, events: int, data: Any = None) -> selectors.SelectorKey:
        return self._real.modify(fileobj, events, data)

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        # Nothing outside the world feeds a node (no thread, no socket; the loop's
        # self-pipe is never written: `NodeLoop._write_to_self`), so there is nothing to poll.
        return []

    def get_key(self, fileobj: Any) -> selectors.SelectorKey:
        return self._real.get_key(fileobj)

    def get_map(self) -> Mapping[Any, selectors.SelectorKey]:
        return self._real.get_map()

    def close(self) -> None:
        self._real.close()


class NodeLoop(asyncio.SelectorEventLoop):
    """One node's event loop on the world's clock (see the module docstring)."""

    def __init__(self, world: World, name: str) -> None:
        self.world = world
        self.name = name
        self.frozen_until = -math.inf  # world time before which the node does not run
        self.dead = False
        super().__init__(_PollingSelector())

    def time(self) -> float:
        return self.world.now

    # Anything scheduled on this loop may move its next callback: the world looks again.
    def call_soon(self, *args: Any, **kwargs: Any) -> asyncio.Handle:  # type: ignore[override]
        self.world.touched.add(self)
        return super().call_soon(*args, **kwargs)

    def call_soon_threadsafe(self, *args: Any, **kwargs: Any) -> asyncio.Handle:  # type: ignore[override]
        self.world.touched.add(self)
        return super().call_soon_threadsafe(*args, **kwargs)

    def call_at(self, *args: Any, **kwargs: Any) -> asyncio.TimerHandle:  # type: ignore[override]
        self.world.touched.add(self)
        return super().call_at(*args, **kwargs)

    def _write_to_self(self) -> None:
        """No other thread feeds this loop: nothing to wake (`call_soon_threadsafe` from
        the loop's own thread is then just `call_soon`)."""

    def next_due(self) -> float:
        """World time of this node's next callback (inf: none; now: one is ready)."""
        if self.dead:
            return math.inf
        if self._ready:  # type: ignore[attr-defined]
            due = self.world.now
        else:
            scheduled = self._scheduled  # type: ignore[attr-defined]
            while scheduled and scheduled[0]._cancelled:
                heapq.heappop(scheduled)._scheduled = False
                self._timer_cancelled_count -= 1  # type: ignore[attr-defined]
            due = scheduled[0]._when if scheduled else math.inf
        return max(due, self.frozen_until)

    def step(self) -> None:
        """One iteration of this loop at the world's time, as the running loop."""
        asyncio.events._set_running_loop(self)
        try:
            self._run_once()  # type: ignore[attr-defined]
        finally:
            asyncio.events._set_running_loop(None)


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

        Raises `StuckWorld` when no node has anything left to run before either."""
        dues: dict[int, float] = {}  # node index -> its next callback's time
        heap: list[tuple[float, int]] = []  # (due, index); stale entries skipped
        index = {id(n): k for k, n in enumerate(self.nodes)}
        self.touched = set(self.nodes)
        while done is None or not done():
            if len(index) != len(self.nodes):  # a node was added (a restarted agent)
                index = {id(n): k for k, n in enumerate(self.nodes)}
                self.touched.update(self.nodes)
            for node in self.touched:
                k = index[id(node)]
                due = node.next_due()
                if dues.get(k) != due:
                    dues[k] = due
                    heapq.heappush(heap, (due, k))
            self.touched.clear()
            while heap and dues[heap[0][1]] != heap[0][0]:
                heapq.heappop(heap)
            due, k = heap[0] if heap else (math.inf, -1)
            if until is not None and due > until:
                self.now = max(self.now, until)
                return
            if math.isinf(due):
                raise StuckWorld("no node has anything scheduled: the rehearsal is stuck")
            self.now = max(self.now, due)
            node = self.nodes[k]
            node.step()
            self.touched.add(node)

    def run_until_complete(self, node: NodeLoop, awaitable: Any) -> Any:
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
                    if not node._ready:  # type: ignore[attr-defined]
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
