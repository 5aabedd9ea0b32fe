"""The ground station's commands going out: one sequence, sealed, never dropped, retried.

Commands AND the mission hand-out go out with congestion control BLOCK and priority
REAL_TIME (a land command must not be dropped): they share one sequence number per
sender, which the agents check in order, so they must share one priority too, or a
heartbeat overtakes a hand-out put just before it and the agent drops the hand-out as
`out_of_order`. Sequence numbers start at the wall-clock millisecond so that a restarted
ground station (or a one-shot `mission land`) is never taken for a replay by the agents.
Everything goes out sealed by the station's `codec` (fadar/codec.py). A mission step's
commands are timed (`at`, `command_retry.command_lead` s from now) and followed until
every agent has answered them (`command_retry.CommandRetry`); the heartbeat (the agents'
ground-silence failsafe) sends the retries that are due.
"""

from __future__ import annotations

import asyncio
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Literal

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import Codec
from visswarm_fly.fadar.messages import Command, Status, encode_command, mission_text_hash
from visswarm_fly.fadar.session_port import Session
from visswarm_fly.ground.command_retry import (
    DEFAULT_LEAD,
    CommandRetry,
    command_lead,
    execution_time,
)
from visswarm_fly.orders import Heartbeat, MissionHandOut, Order
from visswarm_fly.timebase import Clock


class CommandSender:
    """Puts the commands of `sender` for the agents `ids` of `swarm` on `session`; each
    one sent is handed to `noted`; a retry that cannot be sent is counted in `dropped`."""

    def __init__(
        self,
        session: Session,
        swarm: str,
        ids: tuple[int, ...],
        codec: Codec,
        clock: Clock,
        sender: str,
        noted: Callable[[Command], None],
        dropped: Counter[str],
    ) -> None:
        self.session = session
        self.swarm = swarm
        self.ids = ids
        self.codec = codec
        self.clock = clock
        self.sender = sender
        self._noted = noted
        self._dropped = dropped
        self._seq = int(self.clock.time() * 1000)
        self.lead = DEFAULT_LEAD  # at least; longer for agents whose commands arrive later
        self.retry = CommandRetry()
        self.command_delays: dict[int, float] = {}  # agent -> its status's command_delay, s

    def send(
        self, order: Order, target: int | Literal["all"] = keys.ALL, at: float | None = None
    ) -> Command:
        """Put one command of `order` on cmd/<target> (or cmd/all), to be carried out at
        `at` (unix s; None: on arrival); returns it (its seq identifies the ack)."""
        return self._put(order, target, keys.cmd_key(self.swarm, target), at)

    def send_to(
        self, order: Order, agents: Iterable[int], at: float | None = None
    ) -> list[Command]:
        """One command for `agents`: a single cmd/all when that is every mission agent."""
        agents = tuple(agents)
        if set(agents) == set(self.ids):
            return [self.send(order, keys.ALL, at)]
        return [self.send(order, agent_id, at) for agent_id in agents]

    def send_step(self, order: Order, agents: Iterable[int]) -> list[Command]:
        """A mission step's command for `agents`, to be carried out by all at `lead` s from
        now (`at`), followed until each agent has answered it (`command_retry`)."""
        agents = tuple(agents)
        lead = command_lead(self.command_delays.values(), self.lead)
        at = execution_time(self.clock.time(), lead)
        commands = self.send_to(order, agents, at)
        for command in commands:
            targets = set(agents) if command.target == keys.ALL else {int(command.target)}
            # Answered when carried out: retries count from the execution time.
            self.retry.sent(order, at, command.seq, targets, self.clock.monotonic() + lead)
        return commands

    def hand_out_mission(self, text: str) -> Command:
        """Put the mission file's text on the mission key (agents take it on the ground).

        Same priority as every command: one sequence, one queue, received in order."""
        order = MissionHandOut(mission_yaml=text, mission_hash=mission_text_hash(text))
        return self._put(order, keys.ALL, keys.mission_key(self.swarm), None)

    def answered(self, status: Status) -> None:
        """An agent's status: the ack it carries answers our step commands; its command
        delay makes the lead longer."""
        if status.ack is not None:
            self.retry.acked(status.id, status.ack.seq)
        if status.command_delay is not None:
            self.command_delays[status.id] = status.command_delay

    def resend_due(self) -> None:
        """Send again the step commands an agent has not answered in time."""
        for resend in self.retry.due(self.clock.monotonic(), self.command_delays):
            try:
                self.send(resend.order, resend.agent_id, resend.at)
            except Exception as error:  # a closed session: the next beat tries again
                self._dropped[f"resend_{type(error).__name__}"] += 1

    async def beat(self, period: float) -> None:
        """The keep-alive heartbeat to cmd/all every `period` s, and the retries due."""
        while True:
            self.send(Heartbeat())
            self.resend_due()
            await asyncio.sleep(period)

    def _put(
        self, order: Order, target: int | Literal["all"], key: str, at: float | None
    ) -> Command:
        import zenoh

        self._seq += 1
        command = Command(
            seq=self._seq,
            stamp=self.clock.time(),
            sender=self.sender,
            target=target,
            order=order,
            at=at,
        )
        self.session.put(
            key,
            self.codec.seal(encode_command(command), command.stamp, key),
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.REAL_TIME,
        )
        self._noted(command)
        return command


__all__ = ["CommandSender"]
