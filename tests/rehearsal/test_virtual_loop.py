"""The virtual-time event loop: sleeps, timers and timeouts run in order without waiting."""

from __future__ import annotations

import asyncio
import time

import pytest

from visswarm_fly.rehearsal.virtual_loop import StuckLoop, VirtualTimeLoop


def _run(coro_factory):  # type: ignore[no-untyped-def]
    loop = VirtualTimeLoop()
    try:
        return loop, loop.run_until_complete(coro_factory(loop))
    finally:
        loop.close()


def test_an_hour_of_timers_passes_without_waiting_and_in_order() -> None:
    order: list[tuple[float, str]] = []

    async def ticker(loop: VirtualTimeLoop, name: str, period: float, n: int) -> None:
        for _ in range(n):
            await asyncio.sleep(period)
            order.append((round(loop.time(), 6), name))

    async def main(loop: VirtualTimeLoop) -> float:
        started = time.monotonic()
        await asyncio.gather(ticker(loop, "30 Hz", 1 / 30, 30 * 3600), ticker(loop, "10 Hz", 0.1,
                                                                            10 * 3600))  # fmt: skip
        return time.monotonic() - started

    _, wall = _run(main)
    assert order[-1][0] == pytest.approx(3600.0)
    assert [t for t, _ in order] == sorted(t for t, _ in order)
    assert len(order) == 40 * 3600
    assert wall < 60.0  # an hour of virtual time; generous for a loaded machine


def test_timeouts_and_call_at_use_virtual_time() -> None:
    async def main(loop: VirtualTimeLoop) -> list[float]:
        seen: list[float] = []
        loop.call_at(7.5, lambda: seen.append(loop.time()))
        with pytest.raises(TimeoutError):
            async with asyncio.timeout(5.0):
                await asyncio.Event().wait()
        seen.append(loop.time())
        await asyncio.sleep(3.0)
        return seen

    _, seen = _run(main)
    assert seen == [5.0, 7.5]


def test_the_virtual_wall_clock_follows_the_loop() -> None:
    async def main(loop: VirtualTimeLoop) -> tuple[float, float]:
        await asyncio.sleep(2.0)
        return loop.clock.monotonic(), loop.clock.time() - loop.unix_epoch

    _, (monotonic, wall) = _run(main)
    assert monotonic == wall == 2.0


def test_waiting_for_nothing_is_reported_not_hung() -> None:
    async def main(loop: VirtualTimeLoop) -> None:
        await asyncio.get_running_loop().create_future()

    with pytest.raises(StuckLoop):
        _run(main)
