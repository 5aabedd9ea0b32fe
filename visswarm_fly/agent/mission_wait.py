"""An agent before and while it takes a mission: the handed-out text read by the one
loader (`mission_from_text`), the status it sends while it has none (`WaitingStatus`) and
its answers to commands (`ack_of`). Stamps in unix s.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from visswarm_fly.fadar.exchange import StatusPublisher
from visswarm_fly.fadar.messages import Ack, Command, Status
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.mission.schema import Mission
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


__all__ = ["NO_MISSION", "WaitingStatus", "ack_of", "mission_from_text"]
