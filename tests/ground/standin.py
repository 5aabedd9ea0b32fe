"""Agent stand-ins for ground-station tests: the real FADAR parts (CommandChannel,
StatusPublisher, liveliness tokens) on real Zenoh, with a scripted reaction to commands.

A stand-in reports `idle` with the mission's settings until it is told to take off; then it
reports `after_takeoff` (armed, in the air). With `flies=False` (default) that is all: a
vehicle that cannot land. With `flies=True` it follows the station's phases at once: goto
puts it at the position (its pose, 10 Hz, says so), swarm on / resume -> `swarm`, land ->
`idle` and disarmed. It acknowledges every command but heartbeats and mission hand-outs,
like the real agent; `answers` maps a command kind to (accepted, reason) (default: accepted).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from dataclasses import dataclass, field
from typing import Any

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.exchange import CommandChannel, StatusPublisher
from visswarm_fly.fadar.geodesy import enu_to_geodetic
from visswarm_fly.fadar.messages import Ack, Command, Pose, Status, encode_pose
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Goto

NEXT_STATE = {"goto": "goto", "swarm": "swarm", "resume": "swarm", "land": "idle", "hold": "hold"}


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
    flies: bool = False
    position: tuple[float, float, float] | None = None  # ENU m, once it flies

    def handle(self, command: Command) -> None:
        if command.kind in ("heartbeat", "mission"):
            return
        self.commands.append(command)
        accepted, reason = self.answers.get(command.kind, (True, ""))
        if accepted and command.kind == "takeoff":
            self.state = self.after_takeoff
        elif accepted and self.flies and command.kind in NEXT_STATE:
            self.state = NEXT_STATE[command.kind]
            if isinstance(command.order, Goto):
                self.position = command.order.position
            if command.kind in ("swarm", "resume"):
                self.last_error = ""
        self.ack = Ack(seq=command.seq, accepted=accepted, reason=reason, kind=command.kind)

    def status(self, seq: int) -> Status:
        airborne = self.state != "idle"
        return Status(
            id=self.agent_id, seq=seq, stamp=time.time(), state=self.state,
            armed=airborne, in_air=airborne, last_error=self.last_error,
            settings_hash=self.mission.settings_hash(self.agent_id), ack=self.ack,
            position=self.position,
        )

    def pose(self, seq: int) -> Pose | None:
        if self.position is None:
            return None
        lat, lon, alt = enu_to_geodetic(self.position, self.mission.origin)
        return Pose(id=self.agent_id, seq=seq, stamp=time.time(), lat=float(lat),
                    lon=float(lon), alt=float(alt), vel_ned=(0.0, 0.0, 0.0))


async def run_standins(session: Any, standins: list[StandIn], stop: asyncio.Event) -> None:
    """Serve the stand-ins on `session` until `stop` is set (status at 5 Hz, poses 10 Hz)."""
    loop = asyncio.get_running_loop()
    swarm = standins[0].swarm
    channels = [CommandChannel(session, swarm, s.agent_id, loop) for s in standins]
    publishers = [StatusPublisher(session, swarm, s.agent_id) for s in standins]
    tokens = [session.liveliness().declare_token(keys.alive_key(swarm, s.agent_id))
              for s in standins]
    poses = [session.declare_publisher(keys.pose_key(swarm, s.agent_id)) for s in standins]
    for channel in channels:
        channel.start()
    seq = 0
    try:
        while not stop.is_set():
            seq += 1
            for standin, channel, publisher, pose_out in zip(
                standins, channels, publishers, poses, strict=True
            ):
                while not channel.queue.empty():
                    standin.handle(channel.queue.get_nowait())
                if seq % 2:
                    publisher.publish(standin.status(seq))
                pose = standin.pose(seq)
                if pose is not None:
                    pose_out.put(encode_pose(pose))
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), 0.1)
    finally:
        for channel in channels:
            channel.close()
        for publisher in publishers:
            publisher.close()
        for entity in tokens + poses:
            with contextlib.suppress(Exception):
                entity.undeclare()
