"""The ground station's commands on cmd/all, cmd/<id> and its mission hand-out, put in
sequence order, all reach the agent's own `CommandChannel` on real Zenoh: none is dropped as
out-of-order (Zenoh delivers each subscriber's samples on its own thread, so the keys
overtake each other; the agent orders by sender and key, and the ground station puts
them all at one priority)."""

from __future__ import annotations

import asyncio
import time

import pytest

from tests.ports import free_port_block
from visswarm_fly.fadar.exchange import CommandChannel
from visswarm_fly.fadar.session import loopback_settings, open_session
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.orders import Goto, Heartbeat

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]
MISSION = parse_mission(
    {"name": "order", "swarm": {"agents": 1, "radius": 0.5,
                                "start": {"positions": [[0, 0, 10]]}}},
    "order.yaml",
)


@pytest.mark.asyncio
async def test_hand_out_and_heartbeats_arrive_in_sequence_order() -> None:
    base = free_port_block(2)
    loop = asyncio.get_running_loop()
    ground_s, agent_s = await asyncio.gather(
        asyncio.to_thread(open_session, loopback_settings(base, 0, 1)),
        asyncio.to_thread(open_session, loopback_settings(base, 1, 1)),
    )
    link = GroundLink(ground_s, "order", MISSION, loop)
    channel = CommandChannel(agent_s, "order", 1, loop)
    try:
        channel.start()
        link.start(heartbeat_hz=None)
        deadline = time.monotonic() + 10.0
        while channel.last_heard is None:  # the two sessions find each other
            assert time.monotonic() < deadline, "no command arrived"
            link.send(Heartbeat())
            await asyncio.sleep(0.1)
        text = "name: order\n" + "# a mission file of realistic size\n" * 200
        sent = 0
        # As `mission run` does, interleaved: hand-outs, commands, heartbeats; 5 rounds a
        # second: 5 times its hand-outs, the most the agent's intake takes (fadar/intake.py).
        for _ in range(20):
            link.hand_out_mission(text)
            link.send(Heartbeat())
            link.send(Goto((0.0, 0.0, 10.0)), 1)
            link.send(Heartbeat())
            sent += 4
            await asyncio.sleep(0.2)
        await asyncio.sleep(1.5)
        received = channel.queue.qsize()
    finally:
        link.close()
        channel.close()
        await asyncio.gather(asyncio.to_thread(ground_s.close), asyncio.to_thread(agent_s.close))
    assert dict(channel.dropped) == {}, channel.dropped
    assert received >= sent
