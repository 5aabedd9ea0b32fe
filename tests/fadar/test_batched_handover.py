"""`BatchedHandover`: items put from several threads all run on the loop, each thread's in
its order, none lost or run twice, with fewer loop wake-ups than items when they come in
bursts; a raising handler does not stop the rest of its batch."""

from __future__ import annotations

import asyncio
import threading
from typing import Any

from visswarm_fly.fadar import handover as shell
from visswarm_fly.fadar.handover import BatchedHandover


def test_every_item_runs_once_on_the_loop_in_order_per_thread() -> None:
    seen: list[tuple[int, int]] = []
    threads_seen: set[int] = set()
    wakeups = 0
    real_hand_over = shell.hand_over

    def counting(loop: asyncio.AbstractEventLoop, handler: Any, *args: Any) -> None:
        nonlocal wakeups
        wakeups += 1
        real_hand_over(loop, handler, *args)

    async def main() -> None:
        loop = asyncio.get_running_loop()

        def handler(sender: int, k: int) -> None:
            threads_seen.add(threading.get_ident())
            seen.append((sender, k))

        per_thread = 5000
        handover = BatchedHandover(loop, handler, capacity=4 * per_thread)  # nothing refused

        def send(sender: int) -> None:
            for k in range(per_thread):
                handover.put(sender, k)

        workers = [threading.Thread(target=send, args=(s,)) for s in range(4)]
        for w in workers:
            w.start()
        while any(w.is_alive() for w in workers):
            await asyncio.sleep(0.001)
        for w in workers:
            w.join()
        for _ in range(100):  # the last drain may still be queued
            if len(seen) == 4 * per_thread:
                break
            await asyncio.sleep(0.01)
        assert threads_seen == {threading.get_ident()}  # only ever on the loop's thread
        for sender in range(4):
            assert [k for s, k in seen if s == sender] == list(range(per_thread))
        assert len(seen) == 4 * per_thread

    shell.hand_over = counting  # type: ignore[assignment]
    try:
        asyncio.run(main())
    finally:
        shell.hand_over = real_hand_over  # type: ignore[assignment]
    assert 1 <= wakeups < 4 * 5000  # bursts share wake-ups


def test_a_raising_handler_is_reported_and_the_batch_goes_on() -> None:
    ran: list[int] = []
    reported: list[BaseException] = []

    async def main() -> None:
        loop = asyncio.get_running_loop()
        loop.set_exception_handler(lambda _loop, context: reported.append(context["exception"]))

        def handler(k: int) -> None:
            ran.append(k)
            if k == 1:
                raise ValueError("bad item")

        handover = BatchedHandover(loop, handler)
        for k in range(4):  # from the loop's own thread: one batch
            handover.put(k)
        await asyncio.sleep(0.05)

    asyncio.run(main())
    assert ran == [0, 1, 2, 3]
    assert len(reported) == 1 and isinstance(reported[0], ValueError)
