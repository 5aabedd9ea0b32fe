"""Agent stand-ins for ground-station tests: the real FADAR parts (CommandChannel,
StatusPublisher, liveliness tokens) on real Zenoh, with a scripted reaction to commands.

A stand-in reports `idle` with the mission's settings until it is told to take off; then it
reports `after_takeoff` (armed, in the air) and never lands: a vehicle that cannot land.
It acknowledges every command but heartbeats and mission hand-outs, like the real agent;
`answers` maps a command kind to (accepted, reason) (default: accepted).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from dataclasses import dataclass, field
from typing import Any

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.exchange import CommandChannel, StatusPublisher
from visswarm_fly.fadar.messages import Ack, Command, Status
from visswarm_fly.mission.schema import Mission


@dataclass
class StandIn:
    agent_id: int
    mission: Mission
    swarm: str
    state: str = "idle"
    after_takeoff: str = "taking_off"
    last_error: str = ""
    answers: dict[str, tuple[bool, str]] = field(default_factory=dict)
    commands: list[Command] = field(default_factory=list)
    ack: Ack | None = None

    def handle(self, command: Command) -> None:
        if command.kind in ("heartbeat", "mission"):
            return
        self.commands.append(command)
        accepted, reason = self.answers.get(command.kind, (True, ""))
        if accepted and command.kind == "takeoff":
            self.state = self.after_takeoff
        self.ack = Ack(seq=command.seq, accepted=accepted, reason=reason, kind=command.kind)

    def status(self, seq: int) -> Status:
        airborne = self.state != "idle"
        return Status(
            id=self.agent_id, seq=seq, stamp=time.time(), state=self.state,
            armed=airborne, in_air=airborne, last_error=self.last_error,
            settings_hash=self.mission.settings_hash(self.agent_id), ack=self.ack,
        )  # fmt: skip


async def run_standins(session: Any, standins: list[StandIn], stop: asyncio.Event) -> None:
    """Serve the stand-ins on `session` until `stop` is set (status at 5 Hz)."""
    loop = asyncio.get_running_loop()
    swarm = standins[0].swarm
    channels = [CommandChannel(session, swarm, s.agent_id, loop) for s in standins]
    publishers = [StatusPublisher(session, swarm, s.agent_id) for s in standins]
    tokens = [session.liveliness().declare_token(keys.alive_key(swarm, s.agent_id))
              for s in standins]  # fmt: skip
    for channel in channels:
        channel.start()
    seq = 0
    try:
        while not stop.is_set():
            seq += 1
            for standin, channel, publisher in zip(standins, channels, publishers, strict=True):
                while not channel.queue.empty():
                    standin.handle(channel.queue.get_nowait())
                publisher.publish(standin.status(seq))
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), 0.2)
    finally:
        for channel in channels:
            channel.close()
        for publisher in publishers:
            publisher.close()
        for token in tokens:
            with contextlib.suppress(Exception):
                token.undeclare()
