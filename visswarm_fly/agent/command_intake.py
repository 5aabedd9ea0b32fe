"""Ground-station commands into the lifecycle: decide, carry out, acknowledge.

`CommandIntake.handle()` drains the command channel once per tick: heartbeats only feed
the ground-silence check (the channel notes when it last heard the ground); a mission
hand-out is taken once per text (it is re-sent at 1 Hz); every other command goes to
`Lifecycle.request` (a `resume` with the reason the agent's facts make it unsafe, from
`safety.resume_blocker`), its accepted effects to the `EffectRunner`, and the answer
into `last_ack`, which the next status carries. A command with an execution time `at`
waits for it in `schedule` (`command_schedule`; decided and acknowledged then).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from visswarm_fly.agent.command_schedule import CommandSchedule
from visswarm_fly.agent.effects import EffectRunner
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.decisions import lifecycle as lc
from visswarm_fly.fadar.exchange import CommandChannel
from visswarm_fly.fadar.messages import Ack, Command
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Heartbeat, MissionHandOut


class CommandIntake:
    """The command channel's queue -> lifecycle decisions -> effects and acknowledgements."""

    def __init__(
        self,
        agent_id: int,
        channel: CommandChannel,
        life: lc.Lifecycle,
        runner: EffectRunner,
        log: RunLog,
        current_mission: Callable[[], Mission],
        take_mission: Callable[[Mission], None],
        *,
        clock: Callable[[], float] = time.time,
        mission_loader: Callable[[str, str], Mission] | None = None,
        mission_digest: str | None = None,
    ) -> None:
        self.id = agent_id
        self.channel = channel
        self.life = life
        self.runner = runner
        self.log = log
        self.current_mission = current_mission
        self.take_mission = take_mission  # installs an accepted hand-out
        self.mission_loader = mission_loader  # checks a handed-out mission's text
        self.mission_digest = mission_digest  # hash of the last handed-out mission text
        self.last_ack: Ack | None = None
        self.schedule = CommandSchedule()
        self.clock = clock  # unix s, the agent's synchronised clock

    def handle(self, blocker: Callable[[Command], str]) -> bool:
        """Every queued command; True if one was answered (then status goes out at once)."""
        handled = False
        arrived = []
        while not self.channel.queue.empty():
            arrived.append(self.channel.queue.get_nowait())
        # Timed commands wait for their time (`command_schedule`, the synchronised clock).
        for command in self.schedule.ready(arrived, self.clock()):
            order = command.order
            if isinstance(order, Heartbeat):
                continue
            if isinstance(order, MissionHandOut):
                if order.mission_hash != self.mission_digest:  # re-sent at 1 Hz: once is enough
                    handled = True
                    self._new_mission(command, order)
                continue
            handled = True
            unsafe = blocker(command)  # resume, swarm on: why it is unsafe now
            decision = self.life.request(lc.Request(order, unsafe))
            self._ack(command, decision.accepted, decision.reason)
            if decision.accepted:
                self.runner.apply(decision.effects)
        return handled

    def _ack(self, command: Command, accepted: bool, reason: str) -> None:
        self.last_ack = Ack(command.seq, accepted, reason[:200], command.kind)
        self.log.event(
            "command", kind=command.kind, seq=command.seq, accepted=accepted, reason=reason,
            state=str(self.life.state),
        )

    def _new_mission(self, command: Command, hand_out: MissionHandOut) -> None:
        digest = hand_out.mission_hash
        self.mission_digest = digest
        decision = self.life.request(lc.Request(hand_out))
        if not decision.accepted:
            self._ack(command, False, decision.reason)
            return
        if self.mission_loader is None:
            self._ack(command, False, "no mission text")
            return
        try:
            mission = self.mission_loader(hand_out.mission_yaml, digest)
        except Exception as error:
            self._ack(command, False, f"bad mission: {error}")
            return
        if self.id not in mission.agent_ids or mission.origin != self.current_mission().origin:
            self._ack(command, False, "mission without this agent or with another origin")
            return
        self.take_mission(mission)
        self._ack(command, True, f"mission {mission.name} {mission.settings_hash(self.id)}")
