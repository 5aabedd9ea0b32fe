"""The ground station's side of Zenoh: poses and status in, commands and heartbeats out.

Everything received is validated and either stored or dropped and counted, exactly like on
the agents (the same `NeighbourTable` and decoders, after the same intake: size caps and
token buckets in Zenoh's thread before any verification, bounded queues to the loop,
fadar/intake.py; a status or pose flood from one agent leaves the heartbeats on time).
Commands AND the mission hand-out go out with congestion control BLOCK and priority
REAL_TIME (a land command must not be dropped): they share one sequence number per
sender, which the agents check in order, so they must share one priority too, or a
heartbeat overtakes a hand-out put just before it and the agent drops the hand-out as
`out_of_order`. Sequence numbers start at the wall-clock millisecond so that a restarted
ground station (or a one-shot `mission land`) is never taken for a replay by the agents.

Everything goes out sealed and comes in opened by the station's `codec` (fadar/codec.py):
signed with the ground key in secure mode, plain with `--insecure`. A status the codec
refuses is counted in `dropped` by the envelope's reason; another process's command it
refuses (not signed by the ground key) as `cmd_<reason>`, and it never reaches the record.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.exchange import sample_parts
from visswarm_fly.fadar.handover import BatchedHandover, Intake, hand_over
from visswarm_fly.fadar.intake import COMMAND_QUEUE, POSE_QUEUE, STATUS_QUEUE, IntakeGate
from visswarm_fly.fadar.message_decoding import decode_command, decode_status
from visswarm_fly.fadar.messages import (
    Command,
    MessageError,
    Status,
    encode_command,
    mission_text_hash,
)
from visswarm_fly.fadar.neighbour_table import Neighbour, NeighbourTable
from visswarm_fly.fadar.session_port import ReceivedSample, Session
from visswarm_fly.ground.command_retry import (
    DEFAULT_LEAD,
    CommandRetry,
    command_lead,
    execution_time,
)
from visswarm_fly.mission.schema import Mission
from visswarm_fly.timebase import SYSTEM_CLOCK, Clock

PoseListener = Callable[[Neighbour], None]
StatusListener = Callable[[Status], None]
CommandListener = Callable[[Command, bool], None]  # (command, sent by this link)


@dataclass(frozen=True)
class ReceivedStatus:
    status: Status
    received: float  # monotonic s
    origin: bytes = b""  # the sender's boot (codec), b"" in plain mode


class GroundLink:
    """Zenoh I/O of the ground station, bridged onto one asyncio loop."""

    def __init__(
        self,
        session: Session,
        swarm: str,
        mission: Mission,
        loop: asyncio.AbstractEventLoop,
        sender: str = "ground",
        pose_timeout: float = 2.0,
        codec: Codec = PLAIN,
        clock: Clock = SYSTEM_CLOCK,
    ) -> None:
        self.clock = clock  # the machine's clocks (or a rehearsal's)
        self.session = session
        self.codec = codec
        self.swarm = swarm
        self.mission = mission
        self.loop = loop
        self.sender = sender
        self.poses = NeighbourTable(mission.origin, mission.agent_ids, None, pose_timeout)
        self.statuses: dict[int, ReceivedStatus] = {}
        self.alive: set[int] = set()
        self.dropped: Counter[str] = Counter()  # status and liveliness problems
        self.pose_listeners: list[PoseListener] = []
        self.status_listeners: list[StatusListener] = []
        # Every command that reaches the swarm: our own (True) and other processes' (False).
        self.command_listeners: list[CommandListener] = []
        self._seq = int(self.clock.time() * 1000)
        # Synchronised step commands (`command_retry`): execution time now + lead, retried
        # until answered.
        self.lead = DEFAULT_LEAD  # at least; longer for agents whose commands arrive later
        self.retry = CommandRetry()
        self.command_delays: dict[int, float] = {}  # agent -> its status's command_delay, s
        self._declared: list[Any] = []
        self._heartbeat: asyncio.Task[None] | None = None

    # ------------------------------------------------------------------ set-up

    def start(self, heartbeat_hz: float | None = 2.0) -> None:
        """Subscribe poses, status, liveliness and other processes' commands (cmd/*,
        mission); start the keep-alive heartbeat (None: off)."""
        import zenoh

        loop, clock = self.loop, self.clock.monotonic
        # Each kind through the intake (fadar/handover.py): size caps and token buckets
        # before any verification, bounded queues to the loop; one gate for all (the
        # signer buckets are a node's across its keys).
        gate = IntakeGate(self.codec.secure)
        poses = BatchedHandover(
            loop, self._on_pose, POSE_QUEUE, on_dropped=self.poses.dropped.update
        )
        statuses = BatchedHandover(
            loop, self._on_status, STATUS_QUEUE, on_dropped=self.dropped.update
        )
        commands = BatchedHandover(
            loop, self._on_command, COMMAND_QUEUE, on_dropped=self._commands_dropped
        )
        on_pose = Intake(gate, poses, clock).on_sample
        on_status = Intake(gate, statuses, clock).on_sample
        on_command = Intake(gate, commands, clock, deletes=False).on_sample

        def on_alive(sample: ReceivedSample) -> None:
            key, _, gone = sample_parts(sample)
            hand_over(loop, self._on_alive, key, not gone)

        liveliness = self.session.liveliness()
        remote = zenoh.Locality.REMOTE  # our own commands are noted when sent
        self._declared = [
            self.session.declare_subscriber(keys.pose_all(self.swarm), on_pose),
            self.session.declare_subscriber(keys.status_all(self.swarm), on_status),
            liveliness.declare_subscriber(keys.alive_all(self.swarm), on_alive, history=True),
            self.session.declare_subscriber(
                keys.cmd_key(self.swarm, keys.ALL).rsplit("/", 1)[0] + "/*",  # cmd/<id>, cmd/all
                on_command,
                allowed_origin=remote,
            ),
            self.session.declare_subscriber(
                keys.mission_key(self.swarm), on_command, allowed_origin=remote
            ),
        ]
        if heartbeat_hz:
            self._heartbeat = loop.create_task(self._beat(1.0 / heartbeat_hz))

    def stop_input(self) -> None:
        """Undeclare every subscriber and forget the listeners: nothing received reaches
        the caller any more (call before closing what the listeners write to)."""
        for entity in reversed(self._declared):
            with contextlib.suppress(Exception):
                entity.undeclare()
        self._declared = []
        self.pose_listeners.clear()
        self.status_listeners.clear()
        self.command_listeners.clear()

    def close(self) -> None:
        if self._heartbeat is not None:
            self._heartbeat.cancel()
            self._heartbeat = None
        self.stop_input()

    async def _beat(self, period: float) -> None:
        while True:
            self.send("heartbeat")
            self.resend_due()
            await asyncio.sleep(period)

    # ------------------------------------------------------------------ input

    def _on_pose(self, key: str, data: bytes, received: float) -> None:
        wall = self.clock.time()
        try:
            opened = self.codec.open(key, data, wall)
        except MessageError as error:  # never recorded as the agent's track
            self.poses.dropped[error.reason] += 1
            return
        neighbour = self.poses.offer_payload(
            key, opened.payload, received, wall, self.swarm, opened.origin
        )
        if neighbour is not None:
            for listener in self.pose_listeners:
                listener(neighbour)

    def _on_status(self, key: str, data: bytes, received: float) -> None:
        try:
            opened = self.codec.open(key, data, self.clock.time())
            agent_id = keys.id_from_key(key, "status", self.swarm)
            status = decode_status(opened.payload)
            if status.id != agent_id:
                raise MessageError("invalid", f"status id {status.id} on key of {agent_id}")
            if agent_id not in self.mission.agent_ids:
                raise MessageError("unknown_id", f"id {agent_id} is not in the mission")
            last = self.statuses.get(agent_id)
            # A restarted agent starts again at seq 0: accept a lower seq after 2 s of
            # silence, or at once from a new authenticated boot (secure mode).
            if (
                last
                and last.origin == opened.origin
                and status.seq <= last.status.seq
                and received - last.received < 2.0
            ):
                raise MessageError("out_of_order", f"status seq {status.seq}")
        except MessageError as error:
            self.dropped[error.reason] += 1
            return
        except ValueError:
            self.dropped["invalid"] += 1
            return
        self.statuses[agent_id] = ReceivedStatus(status, received, opened.origin)
        if status.ack is not None:
            self.retry.acked(agent_id, status.ack.seq)
        if status.command_delay is not None:
            self.command_delays[agent_id] = status.command_delay
        for listener in self.status_listeners:
            listener(status)

    def _commands_dropped(self, counts: Mapping[str, int]) -> None:
        self.dropped.update({f"cmd_{reason}": n for reason, n in counts.items()})

    def _on_command(self, key: str, data: bytes, received: float = 0.0) -> None:
        """Another process's command (a one-shot `mission land`, another ground station)."""
        try:
            opened = self.codec.open(key, data, self.clock.time())
            if opened.origin and opened.origin == self.codec.own_origin:
                raise MessageError("replayed", "our own boot's command, put by another process")
            command = decode_command(opened.payload)
        except MessageError as error:
            self.dropped[f"cmd_{error.reason}"] += 1
            return
        for listener in self.command_listeners:
            listener(command, False)

    def _on_alive(self, key: str, alive: bool) -> None:
        try:
            agent_id = keys.id_from_key(key, "alive", self.swarm)
        except ValueError:
            self.dropped["invalid"] += 1
            return
        self.poses.liveliness(agent_id, alive)
        if alive:
            self.alive.add(agent_id)
        else:
            self.alive.discard(agent_id)

    # ------------------------------------------------------------------ output

    def send(self, kind: str, target: int | str = keys.ALL, **fields: Any) -> Command:
        """Put one command on cmd/<target> (or cmd/all); returns it (its seq identifies the ack)."""
        import zenoh

        self._seq += 1
        command = Command(
            seq=self._seq,
            stamp=self.clock.time(),
            sender=self.sender,
            target=target,  # type: ignore[arg-type]
            kind=kind,  # type: ignore[arg-type]
            **fields,
        )
        key = keys.cmd_key(self.swarm, target)
        self.session.put(
            key,
            self.codec.seal(encode_command(command), command.stamp, key),
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.REAL_TIME,
        )
        self._noted(command)
        return command

    def _noted(self, command: Command) -> None:
        for listener in self.command_listeners:
            listener(command, True)

    def send_to(self, kind: str, agents: Iterable[int], **fields: Any) -> list[Command]:
        """One command for `agents`: a single cmd/all when that is every mission agent."""
        agents = tuple(agents)
        if set(agents) == set(self.mission.agent_ids):
            return [self.send(kind, keys.ALL, **fields)]
        return [self.send(kind, agent_id, **fields) for agent_id in agents]

    def send_step(self, kind: str, agents: Iterable[int], **fields: Any) -> list[Command]:
        """A mission step's command for `agents`, to be carried out by all at `lead` s from
        now (`at`), followed until each agent has answered it (`command_retry`)."""
        agents = tuple(agents)
        lead = command_lead(self.command_delays.values(), self.lead)
        fields = {**fields, "at": execution_time(self.clock.time(), lead)}
        commands = self.send_to(kind, agents, **fields)
        for command in commands:
            targets = set(agents) if command.target == keys.ALL else {int(command.target)}
            # Answered when carried out: retries count from the execution time.
            self.retry.sent(kind, fields, command.seq, targets, self.clock.monotonic() + lead)
        return commands

    def resend_due(self) -> None:
        """Send again the step commands an agent has not answered in time."""
        for resend in self.retry.due(self.clock.monotonic(), self.command_delays):
            try:
                self.send(resend.kind, resend.agent_id, **resend.fields)
            except Exception as error:  # a closed session: the next beat tries again
                self.dropped[f"resend_{type(error).__name__}"] += 1

    def hand_out_mission(self, text: str) -> Command:
        """Put the mission file's text on the mission key (agents take it on the ground).

        Same priority as every command: one sequence, one queue, received in order."""
        import zenoh

        self._seq += 1
        command = Command(
            seq=self._seq,
            stamp=self.clock.time(),
            sender=self.sender,
            target=keys.ALL,
            kind="mission",
            mission_yaml=text,
            mission_hash=mission_text_hash(text),
        )
        key = keys.mission_key(self.swarm)
        self.session.put(
            key,
            self.codec.seal(encode_command(command), command.stamp, key),
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.REAL_TIME,
        )
        self._noted(command)
        return command

    # ------------------------------------------------------------------ views

    def fresh_status(self, agent_id: int, now: float, max_age: float = 2.0) -> Status | None:
        """The agent's last status if it is at most `max_age` s old."""
        entry = self.statuses.get(agent_id)
        if entry is None or now - entry.received > max_age:
            return None
        return entry.status

    def link_age(self, agent_id: int, now: float) -> float | None:
        """Seconds since anything (pose or status) was heard from `agent_id`."""
        times = []
        pose = self.poses.latest(agent_id)
        if pose is not None:
            times.append(pose.received)
        entry = self.statuses.get(agent_id)
        if entry is not None:
            times.append(entry.received)
        return now - max(times) if times else None
