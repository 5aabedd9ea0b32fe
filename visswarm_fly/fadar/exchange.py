"""The agent's side of FADAR over Zenoh: pose exchange, commands in, status out.

Zenoh calls its callbacks on its own threads. Every pose and command callback is an
`Intake` (fadar/handover.py): there, before anything is verified or decoded, a sample
above its kind's size cap or beyond its key's or its claimed signer's token bucket is
refused and counted (`too_large`, `rate_limited`: fadar/intake.py, where the limits
are and why); the rest is copied with its receive time into a bounded `BatchedHandover`
to the asyncio loop (one wake-up per batch, at most 16 items a loop iteration, a full
queue counted `queue_full`). Decoding, validation and all state live on the loop.

QoS: poses and status are latest-value streams, put with congestion control DROP (a slow
link drops an old pose rather than blocking the 30 Hz loop) and `express` (no batching
delay); poses at INTERACTIVE_HIGH so they overtake status (DATA). Commands are put by the
ground station with BLOCK and REAL_TIME: a land command must not be dropped.

Every payload goes out through the node's `codec` (fadar/codec.py: signed envelope, or
plain with `--insecure`) and comes in through it: what it refuses is counted by the
envelope's reason in the same `dropped` counters as every other bad message.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import Counter
from collections.abc import Callable

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.handover import BatchedHandover, Intake, hand_over
from visswarm_fly.fadar.intake import COMMAND_QUEUE, POSE_QUEUE, IntakeGate
from visswarm_fly.fadar.message_decoding import decode_command
from visswarm_fly.fadar.messages import (
    Command,
    MessageError,
    Pose,
    Status,
    encode_pose,
    encode_status,
)
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.fadar.session_port import Declared, Publisher, ReceivedSample, Session
from visswarm_fly.timebase import BlockingRunner, on_a_thread

Clock = Callable[[], float]
MAX_ORIGINS = 4096  # command ordering entries kept (origin, sender, key); then start afresh
# s: a command stamped longer before its arrival is `stale`, half the envelope's stamp
# window (10 s): a delayed or withheld command (a `land`, a target) is worth nothing to an
# attacker after it. Not shorter than the ground station's longest lead
# (ground.command_retry.MAX_LEAD, 5 s); a timed command (`at` = stamp + lead) is stamped
# when sent, not at `at`, and its age is taken at arrival, not when the loop reads it. An
# agent's first start on a fresh install (its kernels compiling) keeps its Zenoh callbacks
# waiting for tens of seconds, past either limit: the heartbeats that waited are dropped,
# the next ones are taken.
COMMAND_MAX_AGE = 5.0
MAX_WAIT_S = 60.0  # s: the longest a received command can have waited for the loop


def sample_parts(sample: ReceivedSample) -> tuple[str, bytes, bool]:
    """(key, payload, is_delete) of a zenoh.Sample, copied out inside the callback."""
    import zenoh

    return (
        str(sample.key_expr),
        sample.payload.to_bytes(),
        sample.kind == zenoh.SampleKind.DELETE,
    )


class FadarExchange:
    """Own pose out at the caller's rate (10 Hz), everyone else's into a `NeighbourTable`.

    Also declares the liveliness token alive/<own id> and follows alive/* so that a peer
    whose process is gone is forgotten at once. `duplicate_id` is set once a pose with our
    own id arrives from another session: the agent must refuse to fly. (In secure mode a
    pose of this very process put back to us is `reflected`, not that: fadar/codec.py.)
    """

    def __init__(
        self,
        session: Session,
        swarm: str,
        own_id: int,
        table: NeighbourTable,
        loop: asyncio.AbstractEventLoop,
        monotonic: Clock = time.monotonic,
        wall: Clock = time.time,
        codec: Codec = PLAIN,
    ) -> None:
        self.session = session
        self.swarm = swarm
        self.own_id = own_id
        self.table = table
        self.loop = loop
        self.monotonic = monotonic
        self.wall = wall
        self.codec = codec
        self._pose_key = keys.pose_key(swarm, own_id)
        self.duplicate_id = False
        self.sent = 0
        self._declared: list[Declared] = []
        self._publisher: Publisher | None = None

    def start(self) -> None:
        """Declare publisher, subscribers and the liveliness token (call on the loop's thread)."""
        import zenoh

        self._publisher = self.session.declare_publisher(
            self._pose_key,
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
            express=True,
        )
        self.codec.note_start(self.wall())  # before subscribing: nothing older is ours
        loop = self.loop
        poses = BatchedHandover(
            loop, self._on_pose, POSE_QUEUE, on_dropped=self.table.dropped.update
        )
        on_pose = Intake(IntakeGate(self.codec.secure), poses, self.monotonic).on_sample

        def on_alive(sample: ReceivedSample) -> None:
            key, _, gone = sample_parts(sample)
            hand_over(loop, self._on_alive, key, not gone)

        self._declared = [
            self._publisher,
            # REMOTE: our own puts are not looped back, so any pose with our id is another process.
            self.session.declare_subscriber(
                keys.pose_all(self.swarm), on_pose, allowed_origin=zenoh.Locality.REMOTE
            ),
            self.session.liveliness().declare_subscriber(
                keys.alive_all(self.swarm), on_alive, history=True
            ),
            self.session.liveliness().declare_token(keys.alive_key(self.swarm, self.own_id)),
        ]

    def publish(self, pose: Pose) -> None:
        """Put our own pose (never blocks; a non-finite pose is refused by the encoder)."""
        if self._publisher is None:
            raise RuntimeError("FadarExchange.start() first")
        self._publisher.put(self.codec.seal(encode_pose(pose), pose.stamp, self._pose_key))
        self.sent += 1

    def close(self) -> None:
        """Undeclare everything (the session itself belongs to the caller)."""
        for entity in reversed(self._declared):
            with contextlib.suppress(Exception):  # the session may be closed already
                entity.undeclare()
        self._declared = []
        self._publisher = None

    def _on_pose(self, key: str, data: bytes, received: float) -> None:
        wall = self.wall()
        try:
            opened = self.codec.open(key, data, wall)
        except MessageError as error:  # signature, signer, replay: never reaches the table
            self.table.dropped[error.reason] += 1
            return
        before = self.table.dropped["duplicate_id"]
        self.table.offer_payload(key, opened.payload, received, wall, self.swarm, opened.origin)
        if self.table.dropped["duplicate_id"] > before:
            self.duplicate_id = True

    def _on_alive(self, key: str, alive: bool) -> None:
        try:
            agent_id = keys.id_from_key(key, "alive", self.swarm)
        except ValueError:
            self.table.dropped["invalid"] += 1
            return
        if agent_id != self.own_id:
            self.table.liveliness(agent_id, alive)


class CommandChannel:
    """Validated commands for one agent: cmd/<id>, cmd/all and the mission hand-out.

    `queue` receives every accepted `Command`, heartbeats included (the agent's
    ground-station silence failsafe watches `last_heard`, the monotonic time of the last
    accepted command). Dropped and counted in `dropped[reason]`: undecodable, invalid,
    non-finite, wrong version, a target that does not match the key or us, a sequence
    number not newer than the last one from the same sender on the same key
    (`out_of_order`: one sequence per sender and key, because Zenoh delivers each
    subscriber's samples on its own thread, so cmd/<id>, cmd/all and mission may
    overtake each other even when they were put in order; in secure mode also per boot
    of the signer, so a restarted ground station is obeyed at once, and only the
    ground's key can move it), whatever the codec refuses (signature, signer, replay:
    the envelope's reasons, `reflected`, and `replayed` for a message stamped before this
    channel started), a stamp older than `max_age` s (`stale`, default COMMAND_MAX_AGE),
    commands arriving while the queue is full (`overflow`), and what the intake refuses
    before any of that (`too_large`, `rate_limited`, `queue_full`: fadar/intake.py).
    """

    def __init__(
        self,
        session: Session,
        swarm: str,
        own_id: int,
        loop: asyncio.AbstractEventLoop,
        max_age: float | None = COMMAND_MAX_AGE,
        queue_size: int = 256,
        monotonic: Clock = time.monotonic,
        wall: Clock = time.time,
        codec: Codec = PLAIN,
    ) -> None:
        self.session = session
        self.swarm = swarm
        self.own_id = own_id
        self.loop = loop
        self.codec = codec
        self.max_age = max_age
        self.monotonic = monotonic
        self.wall = wall
        self.queue: asyncio.Queue[Command] = asyncio.Queue(maxsize=queue_size)
        self.dropped: Counter[str] = Counter()
        self.last_heard: float | None = None
        self._last_seq: dict[tuple[bytes, str, str], int] = {}  # (origin, sender, key) -> seq
        self._declared: list[Declared] = []

    def start(self) -> None:
        self.codec.note_start(self.wall())  # before subscribing: nothing older is ours
        # One loop wake-up per batch, as for poses: a flood of junk commands
        # (tests/rehearsal/test_input_faults.py) costs each agent a pipe write and a loop
        # iteration per message otherwise. One gate for the three keys: the ground's
        # signer bucket is theirs together.
        handover = BatchedHandover(
            self.loop, self.offer, COMMAND_QUEUE, on_dropped=self.dropped.update
        )
        intake = Intake(IntakeGate(self.codec.secure), handover, self.monotonic, deletes=False)
        on_command = intake.on_sample

        self._declared = [
            self.session.declare_subscriber(key, on_command)
            for key in (
                keys.cmd_key(self.swarm, self.own_id),
                keys.cmd_key(self.swarm, keys.ALL),
                keys.mission_key(self.swarm),
            )
        ]

    def close(self) -> None:
        for entity in reversed(self._declared):
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._declared = []

    def offer(self, key: str, data: bytes, received: float) -> Command | None:
        """Validate one received command (on the loop); queue it, or count why it was dropped."""
        try:
            opened = self.codec.open(key, data, self.wall())
            # its age when it arrived, not when this loop got to it (a start-up's busy
            # seconds must not age the commands that waited for it); `received` is on
            # this channel's monotonic clock, and a wait past MAX_WAIT_S cannot be one
            waited = self.monotonic() - received
            arrived = self.wall() - (waited if 0.0 <= waited <= MAX_WAIT_S else 0.0)
            command = self._validate(key, opened.payload, opened.origin, arrived)
        except MessageError as error:
            self.dropped[error.reason] += 1
            return None
        if self.queue.full():
            self.dropped["overflow"] += 1
            return None
        if len(self._last_seq) > MAX_ORIGINS:  # one entry per boot, sender and key: bounded
            self._last_seq.clear()
        self._last_seq[(opened.origin, command.sender, key)] = command.seq
        self.last_heard = received
        self.queue.put_nowait(command)
        return command

    def _validate(self, key: str, payload: bytes, origin: bytes, arrived: float) -> Command:
        command = decode_command(payload)
        if key == keys.mission_key(self.swarm):
            if command.kind != "mission" or command.target != keys.ALL:
                raise MessageError("invalid", "the mission key carries only mission commands")
        elif key == keys.cmd_key(self.swarm, keys.ALL):
            if command.target != keys.ALL:
                raise MessageError("invalid", f"target {command.target} on cmd/all")
        elif command.target != self.own_id:
            raise MessageError("unknown_id", f"target {command.target} on {key}")
        last = self._last_seq.get((origin, command.sender, key))
        if last is not None and command.seq <= last:
            raise MessageError("out_of_order", f"seq {command.seq} after {last}")
        if self.max_age is not None and arrived - command.stamp > self.max_age:
            raise MessageError("stale", f"command {arrived - command.stamp:.1f} s old")
        return command


class StatusPublisher:
    """Puts the agent's `Status` on status/<id> (DROP, express, DATA priority)."""

    def __init__(self, session: Session, swarm: str, own_id: int, codec: Codec = PLAIN) -> None:
        import zenoh

        self.codec = codec
        self._key = keys.status_key(swarm, own_id)
        self._publisher = session.declare_publisher(
            self._key,
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.DATA,
            express=True,
        )

    def publish(self, status: Status) -> None:
        self._publisher.put(self.codec.seal(encode_status(status), status.stamp, self._key))

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._publisher.undeclare()


async def id_in_use(
    session: Session,
    swarm: str,
    agent_id: int,
    wait: float = 1.5,
    monotonic: Clock = time.monotonic,
    run_blocking: BlockingRunner = on_a_thread,
) -> bool:
    """True if another process holds the liveliness token alive/<agent_id> right now.

    Call it BEFORE declaring your own token. Peers may take up to ~1 s to connect after
    the session opens (connect retry), so the token is looked for repeatedly for `wait` s.
    The query blocks (Zenoh's `get`): `run_blocking` runs it (a thread, for real).

    A token carries no signature. In secure mode it counts because the access control
    proves its holder: the session's own configuration (security.zenoh_config, made from
    this node's keyring at its start) lets a token on alive/K in over a link only from
    the certificate of agent K in force (its common name carries its serial: a revoked or
    replaced certificate of agent K matches no subject, so its token never arrives) or from
    the router, whose own configuration checks the same for the node it serves. A running
    agent with the current certificate is found even before it puts anything signed (it
    declares its token before it connects to its vehicle). In plain mode anyone may hold it.
    """
    key = keys.alive_key(swarm, agent_id)

    def query() -> bool:
        replies = session.liveliness().get(key, timeout=0.3)
        return any(reply.ok is not None for reply in replies)

    deadline = monotonic() + wait
    while True:
        if await run_blocking(query):
            return True
        if monotonic() >= deadline:
            return False
        await asyncio.sleep(0.1)
