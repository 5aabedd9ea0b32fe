"""Synchronised commands: a command stamped with an execution time `at` waits until then.

The ground station stamps each mission step's commands with `at` = its clock + a lead
(`ground.command_retry`), so that every agent changes target in the same instant however
late each one's copy arrived. `CommandSchedule` holds such commands until the agent's
synchronised clock (`agent.clock`) reaches `at`, then hands them on in the order they
are due (by `at`, then by arrival). A command without `at` is handed on at once; one that
arrives after its `at` too, and is counted in `late` (the status's `late_commands`).

It also notes how late every command arrives (its stamp to `now`, heartbeats included):
`delay`, the largest of the last 20, goes into the status (`command_delay`) and the ground
station makes its lead longer than that (`ground.command_retry.command_lead`).

Pure: the clock's reading `now` (unix s) is passed in.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

from visswarm_fly.fadar.messages import Command


class CommandSchedule:
    """Timed commands waiting for their time; `ready` hands on what is due."""

    def __init__(self) -> None:
        self._waiting: list[tuple[float, int, Command]] = []  # (at, arrival order, command)
        self._arrivals = 0
        self.late = 0
        # s from each arrived command's stamp (the sender's clock) to its arrival here (ours):
        # the last 20, about 10 s of the ground station's 2 Hz heartbeat.
        self.delays: deque[float] = deque(maxlen=20)

    @property
    def delay(self) -> float | None:
        """The largest recent command delay (s), what the ground station sets its lead from."""
        return max(self.delays) if self.delays else None

    def __len__(self) -> int:
        return len(self._waiting)

    def ready(self, arrived: Iterable[Command], now: float) -> list[Command]:
        """The commands to carry out now: the arrived ones without a time or past it (in
        arrival order), after every waiting one whose time has come."""
        immediate: list[Command] = []
        for command in arrived:
            self.delays.append(now - command.stamp)
            if command.at is None:
                immediate.append(command)
            elif command.at <= now:
                if command.at < now:
                    self.late += 1
                immediate.append(command)
            else:
                self._arrivals += 1
                self._waiting.append((command.at, self._arrivals, command))
        self._waiting.sort(key=lambda entry: (entry[0], entry[1]))
        due = [entry[2] for entry in self._waiting if entry[0] <= now]
        self._waiting = [entry for entry in self._waiting if entry[0] > now]
        return due + immediate
