"""CommandChannel's validation without a network: what reaches the queue, what is counted."""

from __future__ import annotations

import asyncio
from typing import Literal

import pytest

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.exchange import CommandChannel
from visswarm_fly.fadar.messages import Command, encode_command
from visswarm_fly.orders import order_of

NOW = 1.7e9


def command(seq: int, kind: str = "hold", target: int | Literal["all"] = "all",
            sender: str = "ground", stamp: float = NOW) -> bytes:
    return encode_command(Command(seq=seq, stamp=stamp, sender=sender, target=target,
                                  order=order_of(kind)))


@pytest.mark.asyncio
async def test_queue_overflow_sequence_per_sender_and_staleness() -> None:
    channel = CommandChannel(None, "s", 2, asyncio.get_running_loop(), queue_size=2,
                             wall=lambda: NOW)
    all_key, own_key = keys.cmd_key("s", "all"), keys.cmd_key("s", 2)
    assert channel.offer(all_key, command(10), 5.0) is not None
    assert channel.offer(own_key, command(1, target=2, sender="cli"), 5.5) is not None  # own seq
    assert channel.offer(all_key, command(11), 6.0) is None  # queue full
    assert channel.dropped == {"overflow": 1}
    assert channel.last_heard == 5.5
    await channel.queue.get()
    assert channel.offer(all_key, command(10), 6.1) is None  # not newer than 10 from "ground"
    assert channel.offer(all_key, command(12, stamp=NOW - 11.0), 6.2) is None
    assert channel.offer(keys.cmd_key("s", 3), command(13, target=3), 6.3) is None
    assert channel.dropped == {"overflow": 1, "out_of_order": 1, "stale": 1, "unknown_id": 1}
    assert channel.offer(all_key, command(14), 6.4) is not None
    assert channel.last_heard == 6.4
