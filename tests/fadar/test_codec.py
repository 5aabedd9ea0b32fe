"""The codec wired into the FADAR receivers, without a network: signed commands and poses
reach the queue and the table, everything else is counted by the envelope's reason, and
a restarted sender (a new boot) is accepted at once whatever its sequence numbers."""

from __future__ import annotations

import asyncio
import datetime as dt
import time
from pathlib import Path

import pytest

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import PLAIN
from visswarm_fly.fadar.exchange import CommandChannel
from visswarm_fly.fadar.messages import Command, Pose, encode_command, encode_pose
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.mission.schema import Origin
from visswarm_fly.orders import order_of
from visswarm_fly.security.keydir import KeyDir
from visswarm_fly.security.keyring import revoke
from visswarm_fly.security.node import SecureNode, load_node
from visswarm_fly.security.signed_codec import SignedCodec

SWARM = "s"
CMD_ALL = keys.cmd_key(SWARM, "all")


def _command(seq: int, kind: str = "hold", stamp: float | None = None) -> bytes:
    stamp = time.time() if stamp is None else stamp
    return encode_command(Command(seq=seq, stamp=stamp, sender="ground", target="all",
                                  order=order_of(kind)))


def _sealed(node: SecureNode, payload: bytes, key: str, stamp: float | None = None) -> bytes:
    return node.sealer.seal(payload, time.time() if stamp is None else stamp, key)


def _agent(swarm_keys: Path, agent_id: int = 2) -> SignedCodec:
    return SignedCodec(load_node(swarm_keys, f"agent-{agent_id}", SWARM))


@pytest.mark.asyncio
async def test_commands_signed_by_the_ground_only_and_counted_by_reason(swarm_keys: Path) -> None:
    channel = CommandChannel(None, SWARM, 2, asyncio.get_running_loop(), codec=_agent(swarm_keys))
    ground = load_node(swarm_keys, "ground", SWARM)
    mole = load_node(swarm_keys, "agent-3", SWARM)
    good = _sealed(ground, _command(5), CMD_ALL)
    assert channel.offer(CMD_ALL, good, 1.0) is not None
    assert channel.offer(CMD_ALL, good, 1.1) is None  # replayed
    tampered = bytearray(good)
    tampered[len(good) // 2] ^= 1
    assert channel.offer(CMD_ALL, bytes(tampered), 1.2) is None  # bad_signature
    assert channel.offer(CMD_ALL, _sealed(mole, _command(2**53, "heartbeat"), CMD_ALL), 1.3) is None
    assert channel.offer(CMD_ALL, _command(6), 1.4) is None  # plain bytes: undecodable
    old = _sealed(ground, _command(7), CMD_ALL, stamp=time.time() - 60.0)
    assert channel.offer(CMD_ALL, old, 1.5) is None  # stale
    moved = _sealed(ground, _command(8), keys.cmd_key(SWARM, 3))
    assert channel.offer(CMD_ALL, moved, 1.6) is None  # signed for another key
    assert channel.dropped == {"replayed": 1, "bad_signature": 2, "wrong_signer": 1,
                               "undecodable": 1, "stale": 1}
    # A ground-key process's 2^53 moves its own boot only; a restarted station (seq 1) is
    # obeyed at once, and so is the running one.
    other = load_node(swarm_keys, "ground", SWARM)
    assert channel.offer(CMD_ALL, _sealed(other, _command(2**53, "heartbeat"), CMD_ALL), 2.0)
    restarted = load_node(swarm_keys, "ground", SWARM)
    assert channel.offer(CMD_ALL, _sealed(restarted, _command(1), CMD_ALL), 2.1) is not None
    assert channel.offer(CMD_ALL, _sealed(ground, _command(9), CMD_ALL), 2.2) is not None
    assert channel.offer(CMD_ALL, _sealed(restarted, _command(1), CMD_ALL), 2.3) is None
    assert channel.dropped["out_of_order"] == 1  # the same boot, the same payload sequence


@pytest.mark.asyncio
async def test_insecure_mode_keeps_the_sequence_per_sender(swarm_keys: Path) -> None:
    channel = CommandChannel(None, SWARM, 2, asyncio.get_running_loop(), codec=PLAIN)
    assert channel.offer(CMD_ALL, _command(5), 1.0) is not None
    assert channel.offer(CMD_ALL, _command(5), 1.1) is None
    assert channel.dropped == {"out_of_order": 1}


def test_poses_of_a_restarted_agent_are_taken_at_once_and_forgeries_counted(
    swarm_keys: Path,
) -> None:
    origin = Origin(lat=50.0, lon=14.0, alt=300.0)
    codec = _agent(swarm_keys, 1)
    table = NeighbourTable(origin, (1, 2, 3), own_id=1)
    key3 = keys.pose_key(SWARM, 3)

    def pose(seq: int) -> bytes:
        return encode_pose(Pose(3, seq, time.time(), 50.0, 14.0, 310.0, (0.0, 0.0, 0.0)))

    def offer(key: str, data: bytes) -> bool:
        try:
            opened = codec.open(key, data, time.time())
        except ValueError as error:
            table.dropped[getattr(error, "reason", "invalid")] += 1
            return False
        return table.offer_payload(key, opened.payload, 1.0, time.time(), SWARM,
                                   opened.origin) is not None

    first = load_node(swarm_keys, "agent-3", SWARM)
    assert offer(key3, _sealed(first, pose(1000), key3))
    restarted = load_node(swarm_keys, "agent-3", SWARM)
    assert offer(key3, _sealed(restarted, pose(1), key3))  # new boot: seq 1 after 1000
    mole = load_node(swarm_keys, "agent-2", SWARM)
    assert not offer(key3, _sealed(mole, pose(2**53), key3))  # wrong_signer
    key2 = keys.pose_key(SWARM, 2)
    assert not offer(key2, _sealed(mole, pose(2**53), key2))  # pose of 3 on 2's key: invalid
    assert offer(key3, _sealed(restarted, pose(2), key3))
    assert table.dropped == {"wrong_signer": 1, "invalid": 1}


def test_a_revoked_signer_is_counted_revoked(tmp_path: Path) -> None:
    from visswarm_fly.security.keydir import DEFAULT_HOSTS, init_keydir

    now = dt.datetime.now(dt.UTC)
    init_keydir(tmp_path, [1, 2], DEFAULT_HOSTS, now, 30)
    agent2 = load_node(tmp_path, "agent-2", SWARM)
    revoke(KeyDir(tmp_path), ["agent-2"], now)
    codec = SignedCodec(load_node(tmp_path, "agent-1", SWARM))  # configured with the list
    key2 = keys.pose_key(SWARM, 2)
    data = _sealed(agent2, encode_pose(Pose(2, 1, time.time(), 50.0, 14.0, 310.0,
                                            (0.0, 0.0, 0.0))), key2)
    with pytest.raises(ValueError, match="revoked"):
        codec.open(key2, data, time.time())
