"""The intake (fadar/intake.py, fadar/handover.py): size caps per kind, token buckets per
key and per claimed signer with the time passed in, bounded hand-over with bounded work
per loop iteration, every refusal counted by reason; and the real traffic never limited."""

from __future__ import annotations

import asyncio
import itertools
import random
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import zenoh

from visswarm_fly.fadar import intake, keys
from visswarm_fly.fadar.exchange import CommandChannel
from visswarm_fly.fadar.handover import FLUSH_PERIOD, BatchedHandover, Intake
from visswarm_fly.fadar.intake import (
    LIMITS,
    QUEUE_FULL,
    RATE_LIMITED,
    TOO_LARGE,
    IntakeGate,
    TokenBucket,
    bucket_key,
    claimed_signer,
    expected_signer,
    kind_of,
    size_refusal,
    zenoh_size_limits,
)
from visswarm_fly.fadar.messages import MAX_MESSAGE_BYTES, REASONS
from visswarm_fly.security.envelope import MAX_ENVELOPE_BYTES, seal
from visswarm_fly.security.keydir import KeyDir, load_private_key

S = "s"
POSE2, STATUS2, POSE3 = keys.pose_key(S, 2), keys.status_key(S, 2), keys.pose_key(S, 3)
CMD_ALL, CMD2, MISSION = keys.cmd_key(S, keys.ALL), keys.cmd_key(S, 2), keys.mission_key(S)


def envelope(signer: str, size: int = 200) -> bytes:
    """Bytes that look like `signer`'s envelope to the gate (only the header is read)."""
    name = signer.encode()
    return b"VSE1" + bytes((len(name),)) + name + b"\0" * max(0, size - 5 - len(name))


# ------------------------------------------------------------------ pure decisions


def test_new_reasons_are_not_the_decoders() -> None:
    assert set(intake.REASONS).isdisjoint(REASONS)
    assert intake.REASONS == (TOO_LARGE, RATE_LIMITED, QUEUE_FULL)


def test_kinds_buckets_and_expected_signers_of_keys() -> None:
    assert [kind_of(k) for k in (POSE2, STATUS2, CMD_ALL, MISSION, keys.crl_key(S))] == [
        "pose",
        "status",
        "cmd",
        "mission",
        "crl",
    ]
    assert kind_of("visswarm/s/alive/2") == kind_of("junk") == "other"
    assert bucket_key(POSE2) == POSE2 and bucket_key(CMD_ALL) == CMD_ALL
    # keys that name no valid id share one bucket per kind: made-up keys buy no buckets
    made_up = [
        "visswarm/s/pose/0",
        "visswarm/s/pose/256",
        "visswarm/s/pose/x",
        "visswarm/s/pose/a/b",
    ]
    assert {bucket_key(k) for k in made_up} == {"?/pose"}
    assert bucket_key("visswarm/s/cmd/0") == "?/cmd"
    assert expected_signer(POSE2) == expected_signer(STATUS2) == "agent-2"
    assert expected_signer(CMD2) == expected_signer(CMD_ALL) == expected_signer(MISSION) == "ground"
    assert expected_signer(keys.crl_key(S)) is None
    assert expected_signer("visswarm/s/pose/0") is None


def test_size_caps_per_kind() -> None:
    for kind, limit in LIMITS.items():
        key = {
            "pose": POSE2,
            "status": STATUS2,
            "cmd": CMD_ALL,
            "mission": MISSION,
            "crl": keys.crl_key(S),
            "other": "visswarm/s/x/y/z",
        }[kind]
        assert size_refusal(key, limit.max_bytes) is None, kind  # inclusive
        assert size_refusal(key, limit.max_bytes + 1) == TOO_LARGE, kind
    # the mission hand-out keeps the decoders' own limit, envelope included
    assert LIMITS["mission"].max_bytes == MAX_ENVELOPE_BYTES > MAX_MESSAGE_BYTES
    assert LIMITS["pose"].max_bytes < 4 * 1024 < LIMITS["status"].max_bytes


def test_claimed_signer_is_read_unverified_from_the_header(swarm_keys: Path) -> None:
    key = load_private_key(KeyDir(swarm_keys).key("agent-2"))
    sealed = seal(b'{"v":2}', "agent-2", key, b"\1" * 8, 0, 1.0, POSE2)
    assert claimed_signer(sealed) == "agent-2"
    assert claimed_signer(b'{"v":2}') is None  # plain JSON
    assert claimed_signer(b"VSE1\x00agent") is None  # no name
    assert claimed_signer(b"VSE1\x40" + b"a" * 80) is None  # a name too long
    assert claimed_signer(b"") is None


def test_token_bucket_bursts_then_refills_at_its_rate() -> None:
    bucket = TokenBucket(rate=8.0, burst=5.0, now=100.0)  # times exact in binary
    assert [bucket.take(100.0) for _ in range(6)] == [True] * 5 + [False]
    assert not bucket.take(100.0625)  # half a token
    assert bucket.take(100.125) and not bucket.take(100.125)
    assert sum(bucket.take(200.0) for _ in range(20)) == 5  # never more than the burst
    assert not bucket.take(150.0)  # a clock going back refills nothing
    assert bucket.take(200.125)


def test_gate_buckets_per_key_and_per_claimed_signer() -> None:
    gate = IntakeGate(secure=True)
    now = 10.0
    pose = LIMITS["pose"]
    refused = [
        gate.rate_refusal(POSE2, envelope("agent-2"), now) for _ in range(int(pose.burst) + 1)
    ]
    assert refused.count(None) == pose.burst and refused[-1] == RATE_LIMITED
    assert gate.rate_refusal(POSE3, envelope("agent-3"), now) is None  # another key, signer
    # agent-2's status: its own key's bucket, but the signer's bucket is agent-2's, shared
    statuses = [gate.rate_refusal(STATUS2, envelope("agent-2"), now) for _ in range(30)]
    signer_left = intake.SIGNER_LIMITS["agent"].burst - pose.burst
    assert statuses.count(None) == min(signer_left, LIMITS["status"].burst)


def test_a_claim_of_another_signer_drains_nobody_elses_bucket() -> None:
    """agent-3 claiming `ground` on its own pose key is refused by the codec unverified
    (`wrong_signer`): it must not starve the ground's heartbeats."""
    gate = IntakeGate(secure=True)
    for k in range(10_000):
        gate.rate_refusal(POSE3, envelope("ground"), 10.0 + k * 1e-4)
    assert gate.rate_refusal(CMD_ALL, envelope("ground"), 11.0) is None


def test_plain_mode_has_no_signer_buckets() -> None:
    gate = IntakeGate(secure=False)
    for _ in range(int(LIMITS["pose"].burst)):
        assert gate.rate_refusal(POSE2, envelope("agent-2"), 1.0) is None
    for _ in range(int(LIMITS["status"].burst)):  # agent-2's signer bucket would be empty
        assert gate.rate_refusal(STATUS2, envelope("agent-2"), 1.0) is None


def test_the_real_traffic_is_never_limited() -> None:
    """A minute of an agent's intake at the most the real traffic sends, with jitter:
    every peer's poses at 30 Hz (the highest `observation.fadar.rate`), the station's
    heartbeats at 2 Hz with a step's command for every agent and its retries at once,
    the mission hand-out at 1 Hz; and the station's: statuses at 2 Hz plus acks."""
    rng = random.Random(1)
    agent, station = IntakeGate(secure=True), IntakeGate(secure=True)
    arrivals: list[tuple[float, IntakeGate, str, str]] = []
    for peer in range(1, 25):
        t = rng.random()
        while t < 60.0:
            arrivals.append((t, agent, keys.pose_key(S, peer), f"agent-{peer}"))
            arrivals.append((t, station, keys.pose_key(S, peer), f"agent-{peer}"))
            t += rng.uniform(0.0, 2 / 30)  # bunched up to twice as fast
        for t in [k / 2 + rng.uniform(0, 0.4) for k in range(120)]:
            arrivals.append((t, station, keys.status_key(S, peer), f"agent-{peer}"))
        for t in (10.0, 10.01, 10.02, 30.0):  # a step's acks, at once
            arrivals.append((t, station, keys.status_key(S, peer), f"agent-{peer}"))
    for k in range(120):
        arrivals.append((k / 2, agent, CMD_ALL, "ground"))
    for t in (10.0, 10.5, 11.0, 12.0, 30.0):  # a step and its retries, several commands
        for _ in range(4):
            arrivals.append((t, agent, CMD2, "ground"))
            arrivals.append((t, agent, CMD_ALL, "ground"))
    for k in range(60):
        arrivals.append((float(k), agent, MISSION, "ground"))
    refused = Counter(
        gate.rate_refusal(key, envelope(signer), t)
        for t, gate, key, signer in sorted(arrivals, key=lambda a: a[0])
    )
    assert set(refused) == {None}, refused


def test_zenoh_size_limits_stand_outside_the_caps() -> None:
    limits = {item["id"]: item for item in zenoh_size_limits(S)}
    for kind in ("pose", "status", "cmd"):
        item = limits[f"size-{kind}"]
        assert item["flows"] == ["ingress"] and item["messages"] == ["put"]
        assert item["size_limit"] == 4 * LIMITS[kind].max_bytes
    # Zenoh takes the smallest limit of all matching rules: none below the mission's
    assert limits["size-other"]["key_exprs"] == ["visswarm/s/**"]
    assert limits["size-mission"]["size_limit"] == limits["size-other"]["size_limit"]
    assert limits["size-other"]["size_limit"] == MAX_ENVELOPE_BYTES


# ------------------------------------------------------------------ the shell


class FakeSample:
    """What `Intake.on_sample` reads of a zenoh.Sample; `to_bytes` may be forbidden."""

    def __init__(self, key: str, data: bytes, copy: bool = True, delete: bool = False) -> None:
        self.key_expr = key
        self.kind = zenoh.SampleKind.DELETE if delete else zenoh.SampleKind.PUT
        self.payload = FakePayload(data, copy)


class FakePayload:
    def __init__(self, data: bytes, copy: bool) -> None:
        self.data, self.copy = data, copy

    def __len__(self) -> int:
        return len(self.data)

    def to_bytes(self) -> bytes:
        assert self.copy, "a payload refused by its size was copied"
        return self.data


async def _settle() -> None:
    await asyncio.sleep(FLUSH_PERIOD + 0.1)


@pytest.mark.asyncio
async def test_intake_refuses_counts_and_hands_over() -> None:
    loop = asyncio.get_running_loop()
    seen: list[tuple[str, bytes, float]] = []
    dropped: Counter[str] = Counter()
    handover = BatchedHandover(loop, lambda *a: seen.append(a), on_dropped=dropped.update)
    clock = iter(float(k) for k in range(10_000))
    gate = IntakeGate(secure=False)
    cmds = Intake(gate, handover, lambda: next(clock), deletes=False)
    cmds.on_sample(FakeSample(CMD_ALL, b"x" * (LIMITS["cmd"].max_bytes + 1), copy=False))
    cmds.on_sample(FakeSample(CMD_ALL, b"{}", delete=True))  # a command's delete: ignored
    cmds.on_sample(FakeSample(CMD_ALL, b"{}"))
    poses = Intake(gate, handover, lambda: 5000.0)
    for _ in range(int(LIMITS["pose"].burst) + 3):
        poses.on_sample(FakeSample(POSE2, b"{}"))
    poses.on_sample(FakeSample(POSE3, b"", delete=True))  # a pose's delete: as it was
    await _settle()
    assert dropped == {TOO_LARGE: 1, RATE_LIMITED: 3}
    assert seen[0] == (CMD_ALL, b"{}", 0.0)
    assert len(seen) == 1 + LIMITS["pose"].burst + 1


@pytest.mark.asyncio
async def test_a_full_hand_over_refuses_and_counts_and_a_drain_is_bounded() -> None:
    loop = asyncio.get_running_loop()
    ran: list[int] = []
    between: list[int] = []  # how many had run when something else on the loop ran
    dropped: Counter[str] = Counter()
    handover = BatchedHandover(
        loop, ran.append, capacity=100, per_drain=16, on_dropped=dropped.update
    )
    for k in range(130):  # from the loop's own thread: nothing runs until we yield
        handover.put(k)
    for _ in range(10):
        loop.call_soon(lambda: between.append(len(ran)))
    await _settle()
    assert ran == list(range(100))
    assert dropped == {QUEUE_FULL: 30}
    assert between[0] <= 16 and all(b - a <= 16 for a, b in itertools.pairwise(between))


@pytest.mark.asyncio
async def test_the_command_channel_counts_what_its_intake_refuses() -> None:
    subscribers: list[Any] = []

    class Session:
        def declare_subscriber(self, key: str, callback: Any) -> Any:
            subscribers.append(callback)
            return object()

    channel = CommandChannel(Session(), S, 2, asyncio.get_running_loop())
    channel.start()
    assert len(subscribers) == 3
    subscribers[0](FakeSample(CMD2, b"x" * 5000, copy=False))
    for _ in range(int(LIMITS["cmd"].burst) + 2):
        subscribers[1](FakeSample(CMD_ALL, b"not json"))
    await _settle()
    assert channel.dropped[TOO_LARGE] == 1
    assert channel.dropped[RATE_LIMITED] == 2
    assert channel.dropped["undecodable"] == LIMITS["cmd"].burst
