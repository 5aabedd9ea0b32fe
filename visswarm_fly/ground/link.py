"""The ground station's side of Zenoh: poses and status in, commands and heartbeats out.

Everything received is validated and either stored or dropped and counted, exactly like on
the agents (the same `NeighbourTable` and decoders, after the same intake: size caps and
token buckets in Zenoh's thread before any verification, bounded queues to the loop,
fadar/intake.py; a status or pose flood from one agent leaves the heartbeats on time).
What goes out (commands, the mission hand-out, the heartbeat; one sequence, never
dropped, step commands retried until answered) is `ground.command_sender`'s.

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
from typing import Literal

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.exchange import sample_parts
from visswarm_fly.fadar.handover import BatchedHandover, Intake, hand_over
from visswarm_fly.fadar.intake import COMMAND_QUEUE, POSE_QUEUE, STATUS_QUEUE, IntakeGate
from visswarm_fly.fadar.message_decoding import decode_command, decode_status
from visswarm_fly.fadar.messages import Command, MessageError, Status
from visswarm_fly.fadar.neighbour_table import Neighbour, NeighbourTable
from visswarm_fly.fadar.session_port import Declared, ReceivedSample, Session
from visswarm_fly.ground.command_retry import CommandRetry
from visswarm_fly.ground.command_sender import CommandSender
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Order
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
    """Zenoh I/O of the ground station, bridged onto one asyncio loop: what comes in is
    validated and stored here, what goes out is its `commands`' (`CommandSender`)."""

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
        self.poses = NeighbourTable(mission.origin, mission.agent_ids, None, pose_timeout)
        self.statuses: dict[int, ReceivedStatus] = {}
        self.alive: set[int] = set()
        self.dropped: Counter[str] = Counter()  # status and liveliness problems
        self.pose_listeners: list[PoseListener] = []
        self.status_listeners: list[StatusListener] = []
        # Every command that reaches the swarm: our own (True) and other processes' (False).
        self.command_listeners: list[CommandListener] = []
        # What goes out: commands, the hand-out, the heartbeat; step commands retried.
        self.commands = CommandSender(session, swarm, mission.agent_ids, codec, clock, sender,
                                      self._noted, self.dropped)
        self._declared: list[Declared] = []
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
            self._heartbeat = loop.create_task(self.commands.beat(1.0 / heartbeat_hz))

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
        self.commands.answered(status)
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

    @property
    def retry(self) -> CommandRetry:
        """The step commands followed until answered (`command_retry`)."""
        return self.commands.retry

    def send(
        self, order: Order, target: int | Literal["all"] = keys.ALL, at: float | None = None
    ) -> Command:
        """Put one command of `order` on cmd/<target> (or cmd/all), to be carried out at
        `at` (unix s; None: on arrival); returns it (its seq identifies the ack)."""
        return self.commands.send(order, target, at)

    def send_to(
        self, order: Order, agents: Iterable[int], at: float | None = None
    ) -> list[Command]:
        """One command for `agents`: a single cmd/all when that is every mission agent."""
        return self.commands.send_to(order, agents, at)

    def send_step(self, order: Order, agents: Iterable[int]) -> list[Command]:
        """A mission step's command for `agents`, carried out by all at once (`at`) and
        followed until each agent has answered it (`CommandSender.send_step`)."""
        return self.commands.send_step(order, agents)

    def hand_out_mission(self, text: str) -> Command:
        """Put the mission file's text on the mission key (agents take it on the ground)."""
        return self.commands.hand_out_mission(text)

    def _noted(self, command: Command) -> None:
        for listener in self.command_listeners:
            listener(command, True)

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
