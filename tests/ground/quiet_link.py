"""A link stand-in for MissionStation tests that need no network: what the station reads of
a `GroundLink` when it is built, hears commands and closes its run directory."""

from __future__ import annotations

from collections import Counter
from types import SimpleNamespace
from typing import Any

from visswarm_fly.fadar.messages import Status


class QuietLink:
    """No agent is alive; the clock stands at `wall` (unix s, monotonic 0)."""

    def __init__(self, wall: float) -> None:
        self.clock = SimpleNamespace(monotonic=lambda: 0.0, time=lambda: wall)
        self.pose_listeners: list[Any] = []
        self.status_listeners: list[Any] = []
        self.command_listeners: list[Any] = []
        self.poses = SimpleNamespace(dropped=Counter[str](), latest=lambda i: None)
        self.dropped = Counter[str]()
        self.retry = SimpleNamespace(never_acknowledged=[], retries=0)
        self.statuses: dict[int, Status] = {}
        self.alive: set[int] = set()

    def fresh_status(self, agent: int, now: float, max_age: float) -> Status | None:
        return self.statuses.get(agent)

    def stop_input(self) -> None:
        pass
