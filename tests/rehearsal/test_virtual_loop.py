"""Virtual time: nodes' sleeps, timers and timeouts run in lockstep without waiting; a
frozen node runs late, a killed one never again."""

from __future__ import annotations

import asyncio
import heapq
import random
import time

import pytest

from visswarm_fly.rehearsal.virtual_loop import StuckWorld, World


def test_an_hour_of_two_nodes_timers_passes_without_waiting_and_in_order() -> None:
    world = World()
    a, b = world.node("a"), world.node("b")
    order: list[tuple[float, str]] = []

    async def ticker(name: str, period: float, n: int) -> None:
        for _ in range(n):
            await asyncio.sleep(period)
            order.append((round(asyncio.get_running_loop().time(), 6), name))

    started = time.monotonic()
    ta = a.create_task(ticker("a", 1 / 30, 30 * 3600))
    tb = b.create_task(ticker("b", 0.1, 10 * 3600))
    world.run(done=lambda: ta.done() and tb.done())
    wall = time.monotonic() - started
    world.close()
    assert order[-1][0] == pytest.approx(3600.0)
    assert [t for t, _ in order] == sorted(t for t, _ in order)
    assert len(order) == 40 * 3600
    assert wall < 120.0  # an hour of virtual time; generous for a loaded machine


def test_timeouts_and_call_at_use_the_world_s_time() -> None:
    world = World()
    node = world.node("n")

    async def main() -> list[float]:
        loop = asyncio.get_running_loop()
        seen: list[float] = []
        loop.call_at(7.5, lambda: seen.append(loop.time()))
        with pytest.raises(TimeoutError):
            async with asyncio.timeout(5.0):
                await asyncio.Event().wait()
        seen.append(loop.time())
        await asyncio.sleep(3.0)
        return seen

    assert world.run_until_complete(node, main()) == [5.0, 7.5]
    assert world.clock.time() - world.unix_epoch == world.clock.monotonic() == 8.0
    world.close()


def test_a_frozen_node_runs_late_and_a_killed_one_never() -> None:
    world = World()
    frozen, killed, clock = world.node("frozen"), world.node("killed"), world.node("clock")
    ticks: dict[str, list[float]] = {"frozen": [], "killed": []}

    async def tick(name: str) -> None:
        while True:
            await asyncio.sleep(1.0)
            ticks[name].append(asyncio.get_running_loop().time())

    async def faults() -> None:
        await asyncio.sleep(2.5)
        world.freeze(frozen, 3.0)
        world.kill(killed)
        await asyncio.sleep(5.0)

    frozen.create_task(tick("frozen"))
    killed.create_task(tick("killed"))
    world.run_until_complete(clock, faults())
    world.close()
    assert ticks["killed"] == [1.0, 2.0]
    assert ticks["frozen"] == [1.0, 2.0, 5.5, 6.5, 7.5]  # 3.0 ran late at 5.5, then on


def test_waiting_for_nothing_is_reported_not_hung() -> None:
    world = World()
    node = world.node("n")

    async def main() -> None:
        await asyncio.get_running_loop().create_future()

    with pytest.raises(StuckWorld):
        world.run_until_complete(node, main())
    world.close()


def test_timers_due_at_one_time_run_in_the_order_of_asyncio_s_own_heap() -> None:
    world = World()
    node = world.node("n")
    plain = asyncio.new_event_loop()
    rng = random.Random(5)
    ran: list[int] = []
    heap: list[asyncio.TimerHandle] = []  # what BaseEventLoop keeps for the same timers
    for k in range(300):
        when = float(rng.randint(1, 6))
        node.call_at(when, ran.append, k)
        heapq.heappush(heap, asyncio.TimerHandle(when, ran.append, (k,), plain))
    world.run(until=10.0)
    world.close()
    plain.close()
    expected = [heapq.heappop(heap)._args[0] for _ in range(len(heap))]  # type: ignore[attr-defined]
    assert ran == expected
    assert ran != sorted(ran)  # ties are not first come, first served


def test_a_node_in_asyncio_s_debug_mode_runs_the_same() -> None:
    def ticks(debug: bool) -> list[tuple[float, str]]:
        world = World()
        node = world.node("n")
        node.set_debug(debug)
        seen: list[tuple[float, str]] = []

        async def main() -> None:
            loop = asyncio.get_running_loop()
            loop.call_later(0.25, lambda: seen.append((loop.time(), "later")))
            loop.call_soon(lambda: seen.append((loop.time(), "soon")))
            for _ in range(3):
                await asyncio.sleep(0.1)
                seen.append((loop.time(), "tick"))
            loop.call_later(0.05, lambda: seen.append((loop.time(), "never"))).cancel()
            await asyncio.sleep(0.1)

        world.run_until_complete(node, main())
        world.close()
        return seen

    assert ticks(True) == ticks(False)
    assert [what for _, what in ticks(False)] == ["soon", "tick", "tick", "later", "tick"]
