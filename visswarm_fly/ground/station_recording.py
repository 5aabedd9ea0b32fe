"""What the ground station keeps of a flight: the flight record and the run directory.

Every command that reaches the swarm and every agent status go into the flight record
(`ground.record`, its lines into the events); an agent's key heard from two processes at
once in the station's own poses too. From swarm on (`open`), every pose goes into the
run directory's trajectory and each tick's metrics row (with a mission `world`, its
columns: `ground.world_record`) into metrics.csv; `close` writes summary.json.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from visswarm_fly.core import metrics
from visswarm_fly.fadar.messages import Command, Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.ground import plan
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.record import FlightRecord
from visswarm_fly.ground.station_state import StationOptions, StationState
from visswarm_fly.ground.swarm_view import SwarmView
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rundir.refusals import Refusal
from visswarm_fly.rundir.writer import RunWriter

if TYPE_CHECKING:
    from visswarm_fly.ground.world_record import WorldRecord


def _warm_up_metrics() -> None:
    """Load the metrics' compiled kernels now, with everyone on the ground: done by the first
    metrics row after swarm on instead, it blocked the station's loop for ~8 s on a loaded
    2-core machine (0.7 s of CPU), long enough for the agents to hold on ground silence."""
    from visswarm_fly.rundir.writer import SAFETY_DISTANCE

    p = np.array([[0.0, 0.0, 10.0], [6.0, 0.0, 10.0]])
    metrics.metrics_and_close_pairs(p, np.zeros_like(p), SAFETY_DISTANCE, None)


class StationRecording:
    """The flight record (`record`) and run directory (`writer`, from swarm on) of
    `mission` flown through `link`; `world` measures a mission world's columns."""

    def __init__(
        self,
        mission: Mission,
        link: GroundLink,
        view: SwarmView,
        state: StationState,
        options: StationOptions,
        record: FlightRecord,
        world: WorldRecord | None,
        say: Callable[[str], None],
    ) -> None:
        self.mission = mission
        self.link = link
        self.view = view
        self.state = state
        self.options = options
        self.record = record
        self.world = world
        self._say = say
        self.writer: RunWriter | None = None  # from swarm on

    def warm_up(self) -> None:
        """Compile what the first rows would compile, before anyone is in the air."""
        _warm_up_metrics()
        if self.world is not None:
            self.world.warm_up()

    def open(self) -> None:
        """Swarm on: the run directory records from now on (mission time 0)."""
        self.writer = self._new_writer()

    def _new_writer(self) -> RunWriter:
        return RunWriter(self.options.out_dir, self.mission.name, self.mission.agent_ids,
                         world=self.world is not None)

    # ------------------------------------------------------------------ the record

    def on_command(self, command: Command, own: bool) -> bool:
        """A command that reached the swarm (`own`: sent by this station); whether it went
        into the record (not a heartbeat, a repeated hand-out, or the record full)."""
        entry = self.record.command(command, own, self.state.t(), self.state.phase)
        if entry is None:
            return False
        fields = "".join(f" {k}={v}" for k, v in entry.fields.items() if k != "mission_hash")
        origin = "" if own else " (another process)"
        self._say(f"{self.state.at()}command {command.kind}{fields} to {command.target} from "
                  f"{command.sender}{origin}, seq {command.seq}")
        return True

    def on_status(self, status: Status) -> None:
        for line in self.record.status(status, self.state.t(), self.state.phase):
            self._say(self.state.at() + line)
        if self.world is not None:
            for line in self.world.status(status, recording=self.writer is not None):
                self._say(self.state.at() + line)

    # ------------------------------------------------------------------ the run directory

    def on_pose(self, pose: Neighbour) -> None:
        t0 = self.state.t0
        if self.writer is not None and t0 is not None:
            self.writer.add_trajectory(pose.received - t0, [pose.id], [pose.position],
                                       [pose.velocity])
        if pose.id not in self.record.compromised and (
            self.link.poses.speakers.compromised_since(pose.id, pose.received) is not None
        ):  # its key in use twice, heard here
            lines = self.record.key_in_use_twice((pose.id,), "ground", self.state.t(),
                                                 pose.stamp, self.state.phase)
            for line in lines:
                self._say(self.state.at() + line)

    def sample_metrics(self) -> None:
        """One metrics row of the swarm at one instant (`plan.at_one_instant`)."""
        poses, wall = self.view.drawn_poses(), self.state.clock.time()
        world = None
        if self.world is not None and self.writer is not None:  # the world's columns
            world = self.world.measure(self.view.flying_poses(), wall, self.view.statuses())
        if self.writer is not None and poses:
            self.writer.add_metrics(
                self.state.mission_time(),
                plan.at_one_instant(poses, wall),
                [p.velocity for p in poses],
                ids=[p.id for p in poses],
                world=world,
            )

    def close(
        self, landed: bool, code: int, outcome: str, refused: list[Refusal],
        preflight_dropped: dict[str, dict[str, int]],
    ) -> dict[str, object]:
        """Write summary.json (the plots too unless the station leaves in a hurry); the
        summary. `refused`: every refused request of the start or a step."""
        statuses = self.view.statuses()
        extra: dict[str, object] = {
            "source": self.options.source,
            "radius": self.mission.swarm.radius,  # m, the spheres `visswarm-fly view` draws
            "outcome": outcome,
            "exit_status": code,
            "landed": landed,
            "disarmed": all(s is not None and not s.armed for s in statuses.values()),
            "interrupted": self.state.interrupted,
            "commands": self.record.as_json(),
            "refused": [r.as_json() for r in refused],
            "commands_left_out": self.record.left_out,
            "preflight_dropped": preflight_dropped,
            "ground_dropped": dict(self.link.poses.dropped + self.link.dropped),
            "agent_errors": {
                str(i): s.last_error for i, s in statuses.items() if s is not None and s.last_error
            },
            "never_acknowledged": self.link.retry.never_acknowledged,
            "command_retries": self.link.retry.retries,
            "late_commands": {
                str(i): s.late_commands for i, s in statuses.items() if s and s.late_commands
            },
            "agents_dropped": {
                str(i): dict(s.dropped) for i, s in statuses.items() if s is not None
            },
        }
        if self.world is not None:
            extra.update(self.world.summary())
        writer = self.writer or self._new_writer()
        return writer.close(extra, plots=not self.state.hurry)


__all__ = ["StationRecording"]
