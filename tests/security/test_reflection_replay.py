"""Reflection and replay after a restart.

On real Zenoh sessions on loopback with TLS, mutual authentication and the swarm's access
control. The messages are put back by a session holding the certificate the access
control lets put there (a relay or router in the middle, as in test_attacks.py):

- an agent's own pose put back to it is dropped as `reflected` (it never entered its
  replay window, so today it was taken for another process flying with its id:
  `duplicate_id`, and the agent held and refused to fly); a pose signed by its key in
  ANOTHER boot is still `duplicate_id` (another process with our key);
- a restarted agent (a new process: new codec, new boot, fresh replay window) drops a
  `land` and a pose captured before it started (`replayed`), and takes the commands and
  poses sent after its start;
- a command stamped more than `COMMAND_MAX_AGE` s before its arrival is `stale`; the
  ground station's timed step commands (`at` = stamp + lead) are still taken.
"""

from __future__ import annotations

import asyncio
import itertools
import threading
import time
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import pytest

from tests.fadar.test_neighbour_table import ORIGIN, pose_at
from tests.ports import SECURITY, free_port_block
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.exchange import CommandChannel, FadarExchange
from visswarm_fly.fadar.message_decoding import decode_pose
from visswarm_fly.fadar.messages import Command, Pose, encode_command, encode_pose
from visswarm_fly.fadar.neighbour_table import Neighbour, NeighbourTable
from visswarm_fly.fadar.session import ZenohSettings, loopback_settings, open_session
from visswarm_fly.orders import order_of
from visswarm_fly.security.keydir import KeyDir
from visswarm_fly.security.node import SecureNode, load_node
from visswarm_fly.security.signed_codec import SignedCodec
from visswarm_fly.security.zenoh_config import secure_settings

pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]

SWARM = "refl"
AGENTS = 3
JOIN = 60.0  # s: generous, the machine may be busy
LOW, HIGH = SECURITY
POSE1, POSE2 = keys.pose_key(SWARM, 1), keys.pose_key(SWARM, 2)
CMD1 = keys.cmd_key(SWARM, 1)


async def until(
    condition: Callable[[], bool], timeout: float, action: Callable[[], None] | None = None
) -> bool:
    """Poll `condition` every 0.1 s for up to `timeout` s, calling `action` before each look."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if action is not None:
            action()
        if condition():
            return True
        await asyncio.sleep(0.1)
    return condition()


def settings(keydir: KeyDir, base: int, port: int, node: str) -> ZenohSettings:
    """Node `node`'s secured settings, listening on base + `port` (the loopback layout)."""
    return secure_settings(loopback_settings(base, port, AGENTS), keydir, node, SWARM)


async def session_of(keydir: KeyDir, base: int, port: int, node: str) -> Any:
    return await asyncio.to_thread(open_session, settings(keydir, base, port, node))


class Capture:
    """Every payload a session's subscriber receives on `key_expr`, by key (a tap)."""

    def __init__(self, session: Any, key_expr: str) -> None:
        self.lock = threading.Lock()
        self.items: dict[str, list[bytes]] = {}
        session.declare_subscriber(key_expr, self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        with self.lock:
            self.items.setdefault(str(sample.key_expr), []).append(sample.payload.to_bytes())

    def last(self, key: str) -> bytes | None:
        with self.lock:
            values = self.items.get(key)
            return values[-1] if values else None


class RecordingTable(NeighbourTable):
    """A neighbour table that keeps every pose it accepted (to tell which got in)."""

    def __init__(self) -> None:
        super().__init__(ORIGIN, range(1, AGENTS + 1), own_id=1)
        self.taken: list[Pose] = []

    def offer(self, pose: Pose, now: float, wall: float, origin: bytes = b"") -> Neighbour:
        neighbour = super().offer(pose, now, wall, origin)
        self.taken.append(pose)
        return neighbour


class Agent1:
    """One process of agent 1: its session, codec (a fresh boot), commands and poses in."""

    def __init__(self, session: Any, node: SecureNode, loop: asyncio.AbstractEventLoop) -> None:
        self.session = session
        self.codec = SignedCodec(node)
        self.channel = CommandChannel(session, SWARM, 1, loop, codec=self.codec)
        self.table = RecordingTable()
        self.exchange = FadarExchange(session, SWARM, 1, self.table, loop, codec=self.codec)
        self.commands: list[Command] = []
        self.channel.start()
        self.exchange.start()

    def taken(self) -> list[Command]:
        """Every command the channel accepted so far (drained from its queue)."""
        while not self.channel.queue.empty():
            self.commands.append(self.channel.queue.get_nowait())
        return self.commands

    def close(self) -> None:
        self.exchange.close()
        self.channel.close()
        self.session.close()


def sealed_command(ground: SecureNode, seq: int, kind: str, **fields: Any) -> bytes:
    now = time.time()
    command = Command(seq=seq, stamp=now, sender="ground", target=1,
                      order=order_of(kind, **fields))
    return ground.sealer.seal(encode_command(command), now, CMD1)


def sealed_pose(node: SecureNode, agent_id: int, seq: int) -> bytes:
    now = time.time()
    pose = pose_at(agent_id, seq, (5.0, 5.0, 10.0), stamp=now)
    return node.sealer.seal(encode_pose(pose), now, keys.pose_key(SWARM, agent_id))


@pytest.mark.asyncio
async def test_an_agents_own_pose_put_back_is_reflected_not_a_duplicate_id(
    keydir: KeyDir,
) -> None:
    base = free_port_block(AGENTS + 1, LOW, HIGH)
    loop = asyncio.get_running_loop()
    node = load_node(keydir.path, "agent-1", SWARM)
    opened: list[Any] = []
    agent: Agent1 | None = None
    try:
        agent = Agent1(await session_of(keydir, base, 1, "agent-1"), node, loop)
        # A relay in the middle: a session with agent-1's certificate (the access control
        # lets it put pose/1), putting back what it hears from agent 1.
        relay = await session_of(keydir, base, 2, "agent-1")
        opened.append(relay)
        tap = Capture(relay, POSE1)
        seq = itertools.count()
        exchange = agent.exchange

        def publish() -> None:
            exchange.publish(pose_at(1, next(seq), (0.0, 0.0, 10.0), stamp=time.time()))

        assert await until(lambda: tap.last(POSE1) is not None, JOIN, publish)

        def reflect() -> None:
            publish()
            own = tap.last(POSE1)
            assert own is not None
            relay.put(POSE1, own)

        got_back = lambda: agent is not None and agent.table.dropped["reflected"] >= 1  # noqa: E731
        assert await until(got_back, JOIN, reflect), dict(agent.table.dropped)
        assert not exchange.duplicate_id, dict(agent.table.dropped)  # no duplicate-id hold
        assert agent.table.dropped["duplicate_id"] == 0 and agent.table.latest(1) is None
        # Another process with agent-1's key (another boot) is what duplicate_id is for.
        other = load_node(keydir.path, "agent-1", SWARM)
        assert await until(lambda: exchange.duplicate_id, JOIN,
                           lambda: relay.put(POSE1, sealed_pose(other, 1, 0)))
    finally:
        if agent is not None:
            agent.close()
        for session in reversed(opened):
            session.close()


@pytest.mark.asyncio
async def test_a_restarted_agent_drops_a_land_and_a_pose_captured_before_it_started(
    keydir: KeyDir,
) -> None:
    # ports: ground 0, agent 1 (first process) 1, agent 2 2, agent 1 restarted 3, tap 4
    base = free_port_block(AGENTS + 2, LOW, HIGH)
    loop = asyncio.get_running_loop()
    ground = load_node(keydir.path, "ground", SWARM)
    agent2 = load_node(keydir.path, "agent-2", SWARM)
    opened: list[Any] = []
    first: Agent1 | None = None
    restarted: Agent1 | None = None
    try:
        ground_s = await session_of(keydir, base, 0, "ground")
        opened.append(ground_s)
        agent2_s = await session_of(keydir, base, 2, "agent-2")
        opened.append(agent2_s)
        tap_s = await session_of(keydir, base, 4, "ground")  # a man in the middle
        opened.append(tap_s)
        tap = Capture(tap_s, f"{keys.ROOT}/{SWARM}/**")
        first = Agent1(await session_of(keydir, base, 1, "agent-1"),
                       load_node(keydir.path, "agent-1", SWARM), loop)
        seqs = itertools.count(1)
        agent1 = first

        # The first process obeys a genuine land and takes agent 2's poses; the tap has them.
        def land() -> None:
            ground_s.put(CMD1, sealed_command(ground, next(seqs), "land"))

        landed = lambda: any(c.kind == "land" for c in agent1.taken())  # noqa: E731
        assert await until(lambda: landed() and tap.last(CMD1) is not None, JOIN, land)

        def pose2() -> None:
            agent2_s.put(POSE2, sealed_pose(agent2, 2, next(seqs)))

        seen = lambda: bool(agent1.table.taken) and tap.last(POSE2) is not None  # noqa: E731
        assert await until(seen, JOIN, pose2)
        captured_land, captured_pose = tap.last(CMD1), tap.last(POSE2)
        assert captured_land is not None and captured_pose is not None
        inspector = load_node(keydir.path, "agent-3", SWARM)  # reads the capture
        captured_seq = decode_pose(inspector.guard.open(POSE2, captured_pose, time.time())).seq
        first.close()
        first = None

        # The restarted process: a new boot, a fresh replay window, on its own port.
        restarted = Agent1(await session_of(keydir, base, 3, "agent-1"),
                           load_node(keydir.path, "agent-1", SWARM), loop)
        agent1 = restarted

        # The captured land put again, each time followed (same session, key and priority:
        # in order) by a fresh heartbeat the ground seals now, until heartbeats get in.
        def replay_land() -> None:
            tap_s.put(CMD1, captured_land)
            tap_s.put(CMD1, sealed_command(ground, next(seqs), "heartbeat"))

        beat = lambda: any(c.kind == "heartbeat" for c in agent1.taken())  # noqa: E731
        assert await until(beat, JOIN, replay_land), dict(restarted.channel.dropped)
        count = len(agent1.taken())
        replay_land()  # once more with the route surely up: the marker is behind it
        assert await until(lambda: len(agent1.taken()) > count, JOIN)

        # The captured pose of agent 2 again, each followed by a fresh one of agent 2.
        def replay_pose() -> None:
            agent2_s.put(POSE2, captured_pose)
            pose2()

        assert await until(lambda: bool(agent1.table.taken), JOIN, replay_pose)
        count = len(agent1.table.taken)
        replay_pose()
        assert await until(lambda: len(agent1.table.taken) > count, JOIN)

        assert not [c for c in restarted.taken() if c.kind == "land"], restarted.taken()
        assert restarted.channel.dropped["replayed"] >= 1, dict(restarted.channel.dropped)
        assert captured_seq not in [p.seq for p in restarted.table.taken]
        assert restarted.table.dropped["replayed"] >= 1, dict(restarted.table.dropped)
        assert not restarted.exchange.duplicate_id
    finally:
        for agent in (first, restarted):
            if agent is not None:
                agent.close()
        for session in reversed(opened):
            session.close()


class _NoSession:
    """Enough of a Zenoh session for `start()` without a network."""

    def declare_subscriber(self, *args: Any, **kwargs: Any) -> Any:
        return SimpleNamespace(undeclare=lambda: None)


@pytest.mark.asyncio
async def test_the_receivers_start_is_on_the_codecs_clock_and_commands_age_briefly(
    keydir: KeyDir,
) -> None:
    """Virtual time (unix 1.8e9, as the rehearsal's clock): the start the replay floor is
    set from is the channel's own clock, not the host's; and the command max age."""
    from visswarm_fly.ground.command_retry import MAX_LEAD, execution_time

    now = [1.8e9]
    ground = load_node(keydir.path, "ground", SWARM)
    codec = SignedCodec(load_node(keydir.path, "agent-1", SWARM))
    channel = CommandChannel(_NoSession(), SWARM, 1, asyncio.get_running_loop(), codec=codec,
                             wall=lambda: now[0])

    def command(seq: int, stamp: float, kind: str = "hold", at: float | None = None,
                **fields: Any) -> bytes:
        c = Command(seq=seq, stamp=stamp, sender="ground", target=1,
                    order=order_of(kind, **fields), at=at)
        return ground.sealer.seal(encode_command(c), stamp, CMD1)

    before = command(1, now[0] - 1.0)  # sealed before the agent started, arriving after
    channel.start()
    now[0] += 0.5
    assert channel.offer(CMD1, before, 1.0) is None
    assert channel.dropped == {"replayed": 1}
    assert channel.offer(CMD1, command(2, now[0] - 0.2), 1.1) is not None  # after the start
    from visswarm_fly.fadar.exchange import COMMAND_MAX_AGE

    # The ground's step commands: `at` = stamp + lead, the lead made for command delays up
    # to (MAX_LEAD - 0.1) / 2; such a command, at the longest lead, is taken.
    assert COMMAND_MAX_AGE >= MAX_LEAD
    now[0] += 60.0
    delay = (MAX_LEAD - 0.1) / 2
    stamp = now[0] - delay
    timed = command(3, stamp, at=execution_time(stamp, MAX_LEAD))
    assert channel.offer(CMD1, timed, 2.0) is not None
    # Older than the command max age: stale (the envelope's own window is 10 s).
    assert channel.offer(CMD1, command(4, now[0] - COMMAND_MAX_AGE - 0.5, "land"), 2.1) is None
    assert channel.dropped == {"replayed": 1, "stale": 1}
    channel.close()
