"""An agent before and while it takes a mission: where it gets it (`MissionSource`:
`--mission FILE`, or the ground station's hand-out, each checked before it is taken), the
handed-out text read by the one loader (`mission_from_text`), the status it sends while it
has none (`WaitingStatus`) and its answers to commands (`ack_of`). Stamps in unix s,
timeouts in s.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
from pathlib import Path

from visswarm_fly.agent.options import AgentOptions
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.errors import InputError
from visswarm_fly.fadar.exchange import CommandChannel, StatusPublisher
from visswarm_fly.fadar.messages import Ack, Command, Status
from visswarm_fly.mission.loader import load_mission, parse_mission
from visswarm_fly.mission.physical import mission_refusal
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Heartbeat, MissionHandOut
from visswarm_fly.security.revocations import RevocationFeed
from visswarm_fly.timebase import SYSTEM_CLOCK, Clock
from visswarm_fly.yaml_file import parse_yaml


def mission_from_text(text: str, digest: str, log_dir: str | None) -> Mission:
    """A handed-out mission, read from its verified text by the one mission loader (in
    memory: what flies is the text whose hash was checked, never a file that a path could
    swap); a copy is kept beside the run log (created exclusively, owner-only), if any."""
    name = f"mission-{digest[:12]}.yaml"
    mission = parse_mission(parse_yaml(text, name), name)
    if log_dir:
        directory = Path(log_dir)
        directory.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(FileExistsError):  # the same text (its hash names it)
            fd = os.open(directory / name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW,
                         0o600)
            with os.fdopen(fd, "w", encoding="utf-8") as copy:
                copy.write(text)
    return mission


def ack_of(command: Command, accepted: bool, reason: str) -> Ack:
    return Ack(seq=command.seq, accepted=accepted, reason=reason[:200], kind=command.kind)


NO_MISSION = "no mission"


class WaitingStatus:
    """The status of an agent that has no mission yet: `idle`, reason "no mission"."""

    def __init__(self, agent_id: int, clock: Clock = SYSTEM_CLOCK) -> None:
        self.id = agent_id
        self.clock = clock
        self.seq = 0
        self.ack: Ack | None = None  # the answer to the last command (refused: no mission)

    def publish(self, publisher: StatusPublisher) -> None:
        self.seq += 1
        status = Status(id=self.id, seq=self.seq, stamp=self.clock.time(), state="idle",
                        last_error=NO_MISSION, reason=NO_MISSION, ack=self.ack)
        with contextlib.suppress(Exception):  # a network hiccup must not stop the wait
            publisher.publish(status)


class MissionSource:
    """The mission an agent started with `options` flies: its file, or the ground
    station's hand-out from `channel` (meanwhile the waiting status on `status`), waited
    for until `stop` is set; `revocations`: the ground's lists (secure mode), an agent
    whose own key is revoked takes none. `digest` is the hash of the handed-out mission
    taken (None: none taken); refusals come out as `InputError`."""

    def __init__(
        self,
        options: AgentOptions,
        log: RunLog,
        clock: Clock,
        stop: asyncio.Event,
        channel: CommandChannel,
        status: StatusPublisher,
        revocations: RevocationFeed | None,
    ) -> None:
        self.options = options
        self.log = log
        self.waiting = WaitingStatus(options.agent_id, clock)  # before a mission
        self.stop = stop
        self.channel = channel
        self.status = status
        self.revocations = revocations
        self.digest: str | None = None  # of the handed-out mission we fly

    async def get(self) -> Mission | None:
        """The mission to fly (None: a stop signal came first)."""
        o = self.options
        mission: Mission | None
        if o.mission_path:
            mission = load_mission(o.mission_path)
            refusal = self.refusal(mission, handed_out=False)
            if refusal:
                self.log.event("refused", reason=refusal)
                raise InputError(refusal)
        else:
            self.log.event("waiting_for_mission")
            mission = await self._wait_for_mission()
            if mission is None:
                return None
        if o.agent_id not in mission.agent_ids:
            raise InputError(
                f"--id: {o.agent_id} is not one of the mission's agents 1..{mission.swarm.agents}"
            )
        self.log.event("mission", mission=mission.name, hash=mission.settings_hash(o.agent_id))
        return mission

    async def _wait_for_mission(self) -> Mission | None:
        """The ground station's hand-out; meanwhile status `idle`, "no mission", at 2 Hz."""
        o = self.options
        waiting = self.waiting
        revocations = self.revocations
        while True:
            if revocations is not None and revocations.own_revoked:
                self.log.event("refused", reason=revocations.own_revoked)
                raise InputError(f"--keys: {revocations.own_revoked}")
            waiting.publish(self.status)
            command = await self._next_command(1.0 / o.status_hz)
            if command is None:
                if self.stop.is_set():
                    return None
                continue
            order = command.order
            if isinstance(order, MissionHandOut) and order.mission_yaml and order.mission_hash:
                try:
                    mission = self.checked_hand_out(order.mission_yaml, order.mission_hash)
                except InputError as error:
                    self.log.event("bad_mission", error=str(error))
                    waiting.ack = ack_of(command, False, f"bad mission: {error}")
                    continue
                self.digest = order.mission_hash
                return mission
            if not isinstance(order, Heartbeat | MissionHandOut):
                waiting.ack = ack_of(command, False, NO_MISSION)

    def refusal(self, mission: Mission, handed_out: bool) -> str:
        """Why this agent must not take `mission` ("" = it may): it reaches beyond the
        agent's own hard limits (`physical.mission_refusal`), or it was `handed_out` to a
        secured agent without a geofence (unless `--allow-no-geofence`: then said in the log)."""
        o = self.options
        need_geofence = handed_out and o.codec.secure and not o.allow_no_geofence
        refusal = mission_refusal(mission, o.agent_id, o.limits, need_geofence)
        if not refusal and handed_out and o.codec.secure and mission.flight.geofence is None:
            self.log.event("warning", reason="--allow-no-geofence: a mission without a "
                           "geofence is taken; the hard limits alone bound it")
        return refusal

    def checked_hand_out(self, text: str, digest: str) -> Mission:
        """A handed-out mission (the first, or a later one on the ground) read from its
        verified text; InputError when it is bad or this agent must not take it."""
        mission = mission_from_text(text, digest, self.options.log_dir)
        refusal = self.refusal(mission, handed_out=True)
        if refusal:
            raise InputError(refusal)
        return mission

    async def _next_command(self, timeout: float) -> Command | None:
        """The next command within `timeout` s; None on a stop signal or the timeout."""
        get = asyncio.ensure_future(self.channel.queue.get())
        stop = asyncio.ensure_future(self.stop.wait())
        done, pending = await asyncio.wait(
            {get, stop}, timeout=timeout, return_when=asyncio.FIRST_COMPLETED
        )
        for task in pending:
            task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await asyncio.gather(*pending, return_exceptions=True)
        return get.result() if get in done else None


__all__ = ["NO_MISSION", "MissionSource", "WaitingStatus", "ack_of", "mission_from_text"]
