"""FADAR over real Zenoh sessions on loopback (explicit endpoints, multicast scouting off)."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import pytest

from tests.fadar.test_neighbour_table import ORIGIN, pose_at
from tests.ports import FADAR, free_port_block
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.exchange import CommandChannel, FadarExchange, StatusPublisher, id_in_use
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import (
    SCHEMA_VERSION,
    Command,
    Status,
    encode_command,
    encode_pose,
    mission_text_hash,
)
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.fadar.session import loopback_settings, open_session
from visswarm_fly.orders import Land, MissionHandOut, Takeoff, order_of

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]
SWARM = "t"


async def until(condition: Callable[[], bool], timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(0.02)
    return True


async def sessions(base: int, members: tuple[int, ...], agents: int) -> list[Any]:
    return list(
        await asyncio.gather(
            *(asyncio.to_thread(open_session, loopback_settings(base, k, agents)) for k in members)
        )
    )


def exchange(session: Any, own_id: int, peer_timeout: float = 0.5) -> FadarExchange:
    table = NeighbourTable(ORIGIN, range(1, 4), own_id=own_id, peer_timeout=peer_timeout)
    ex = FadarExchange(session, SWARM, own_id, table, asyncio.get_running_loop())
    ex.start()
    return ex


async def fly(exchanges: dict[int, FadarExchange], positions: dict[int, tuple[float, float, float]],
              seconds: float, start_seq: int = 0) -> None:
    for step in range(int(seconds * 10)):
        for agent_id, ex in exchanges.items():
            ex.publish(pose_at(agent_id, start_seq + step, positions[agent_id], stamp=time.time()))
        await asyncio.sleep(0.1)


@pytest.mark.asyncio
async def test_two_agents_see_each_other_and_a_stopped_peer_is_dropped() -> None:
    base = free_port_block(4, *FADAR)
    s1, s2 = await sessions(base, (1, 2), 3)
    try:
        ex1, ex2 = exchange(s1, 1), exchange(s2, 2)
        await fly({1: ex1, 2: ex2}, {1: (0.0, 0.0, 10.0), 2: (12.0, -3.0, 11.0)}, 1.0)
        ids, positions = ex1.table.positions(time.monotonic())
        assert ids == (2,)
        assert np.allclose(positions[0], (12.0, -3.0, 11.0), atol=1e-3)
        assert ex2.table.positions(time.monotonic())[0] == (1,)
        assert ex1.table.alive == {2} and ex2.table.alive == {1}
        assert not ex1.table.dropped and not ex1.duplicate_id
        age = ex2.table.ages(time.monotonic())[1]
        assert 0.0 <= age < 0.5
        # Agent 2's process goes: its liveliness token goes with the session, and only the
        # token moves `alive` and forgets its last pose (`latest`: whatever its age).
        ex2.close()
        s2.close()
        assert await until(lambda: 2 not in ex1.table.alive)
        assert ex1.table.latest(2) is None
        ex1.close()
    finally:
        s1.close()
        s2.close()


@pytest.mark.asyncio
async def test_bad_poses_are_counted_not_delivered_and_duplicate_id_is_seen() -> None:
    base = free_port_block(4, *FADAR)
    s1, s2, s3 = await sessions(base, (1, 2, 3), 3)
    try:
        ex1 = exchange(s1, 1)
        ex2 = exchange(s2, 2)
        await fly({2: ex2}, {2: (5.0, 5.0, 10.0)}, 0.5, start_seq=100)
        assert await until(lambda: ex1.table.latest(2) is not None)
        good = ex1.table.latest(2)
        bad = {
            keys.pose_key(SWARM, 2): [
                b"\x00garbage",
                encode_pose(pose_at(2, 999, (50.0, 0.0, 10.0))).replace(b"50.", b"NaN"),
                encode_pose(pose_at(2, 1, (60.0, 0.0, 10.0), stamp=time.time())),  # old seq
                encode_pose(pose_at(2, 998, (70.0, 0.0, 10.0))).replace(
                    f'"v":{SCHEMA_VERSION}'.encode(), b'"v":7'
                ),
            ],
            keys.pose_key(SWARM, 9): [encode_pose(pose_at(9, 0, (0.0, 0.0, 10.0)))],
        }
        for key, payloads in bad.items():
            for payload in payloads:
                s3.put(key, payload)
        want = {"undecodable": 1, "non_finite": 1, "out_of_order": 1, "wrong_version": 1,
                "unknown_id": 1}
        assert await until(lambda: dict(ex1.table.dropped) == want), ex1.table.dropped
        assert ex1.table.latest(2) == good  # nothing bad moved the neighbour
        # Another process starts with id 1: agent 1 sees its pose and its token.
        assert await id_in_use(s3, SWARM, 1)
        assert not await id_in_use(s3, SWARM, 3, wait=0.3)
        impostor = exchange(s3, 1)
        impostor.publish(pose_at(1, 0, (0.0, 0.0, 10.0), stamp=time.time()))
        assert await until(lambda: ex1.duplicate_id)
        for ex in (ex1, ex2, impostor):
            ex.close()
    finally:
        for s in (s1, s2, s3):
            s.close()


@pytest.mark.asyncio
async def test_command_channel_and_status() -> None:
    base = free_port_block(4, *FADAR)
    ground, agent = await sessions(base, (0, 1), 3)
    try:
        channel = CommandChannel(agent, SWARM, 1, asyncio.get_running_loop())
        channel.start()
        status_pub = StatusPublisher(agent, SWARM, 1)
        statuses: list[bytes] = []
        ground.declare_subscriber(
            keys.status_all(SWARM), lambda s: statuses.append(s.payload.to_bytes())
        )
        await asyncio.sleep(0.3)
        now = time.time()

        def cmd(seq: int, kind: str, target: int | Literal["all"] = "all", **fields: Any) -> bytes:
            return encode_command(Command(seq=seq, stamp=now, sender="ground", target=target,
                                          order=order_of(kind, **fields)))

        text = "name: demo\n"
        digest = mission_text_hash(text)
        good = [
            (keys.cmd_key(SWARM, 1), cmd(1, "takeoff", 1, altitude=10.0)),
            (keys.cmd_key(SWARM, "all"), cmd(2, "heartbeat")),
            (keys.mission_key(SWARM), cmd(3, "mission", mission_yaml=text, mission_hash=digest)),
        ]
        bad = [
            (keys.cmd_key(SWARM, 1), b"{not json"),
            (keys.cmd_key(SWARM, 1), cmd(4, "land", 2)),  # for agent 2 on agent 1's key
            (keys.cmd_key(SWARM, "all"), cmd(5, "land", 1)),  # a single target on cmd/all
            (keys.cmd_key(SWARM, 1), cmd(1, "land", 1)),  # replayed seq (per sender and key)
            (keys.mission_key(SWARM), cmd(6, "land")),
            (
                keys.cmd_key(SWARM, 1),
                encode_command(
                    Command(seq=7, stamp=now - 60, sender="ground", target=1, order=Land())
                ),
            ),
        ]
        for key, payload in good:
            ground.put(key, payload)
            await asyncio.sleep(0.05)  # keep the order of the good ones
        for key, payload in bad:
            ground.put(key, payload)
        received = [await asyncio.wait_for(channel.queue.get(), 5.0) for _ in good]
        assert [c.kind for c in received] == ["takeoff", "heartbeat", "mission"]
        assert received[0].order == Takeoff(10.0)
        assert received[2].order == MissionHandOut(text, digest)
        want = {"undecodable": 1, "unknown_id": 1, "invalid": 2, "out_of_order": 1, "stale": 1}
        assert await until(lambda: dict(channel.dropped) == want), channel.dropped
        assert channel.queue.empty()
        assert channel.last_heard is not None
        status = Status(id=1, seq=0, stamp=now, state="idle", dropped=dict(channel.dropped))
        status_pub.publish(status)
        assert await until(lambda: bool(statuses))
        assert decode_status(statuses[0]) == status
        channel.close()
        status_pub.close()
    finally:
        ground.close()
        agent.close()
