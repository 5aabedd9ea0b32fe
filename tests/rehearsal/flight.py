"""A rehearsed fault flight: the short fault mission through the whole flight stack on
virtual time, at the shipped timeouts, with a silent observer on the bus.

The mission (3 agents unless told): take off to 5 m, fly to the start row, swarm on holding
the row, a shared target 12 m north at mission time 8 s, land when there (or after 25 s).
A test gives the faults (`--fault` specs), per-link impairments and the operator's actions
(`visswarm_fly.rehearsal.operator.Action`: a `mission resume`, a raw put of its own), runs
it, and asserts on what the observer recorded (every status and pose, on the world's
clock) and on the summary (`assert_safe`: no pair below 3 m, every vehicle down and
disarmed, every agent ended as expected).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.geodesy import geodetic_to_enu
from visswarm_fly.fadar.message_decoding import decode_pose, decode_status
from visswarm_fly.fadar.messages import MessageError, Status
from visswarm_fly.mission.faults import parse_fault
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.rehearsal.bus import LinkModel, Sample
from visswarm_fly.rehearsal.operator import Action
from visswarm_fly.rehearsal.runner import Rehearsal

SPACING = 6.0  # m between the start row's agents, along east
# Every agent holds its place from the start until the mission gives it a target (without
# this step each would be a follower from swarm on: the start rule).
HOLD_STEP = {"at": 0.0, "name": "hold", "target": {"agents": "all", "position": "here"}}


def fault_mission(agents: int, name: str, **flight: float) -> dict[str, Any]:
    """The short fault mission (see the module docstring) as mission-file data; the flight
    timeouts are the shipped ones unless `flight` overrides a key."""
    return {
        "name": f"fault-{name}",
        "swarm": {"agents": agents, "radius": 0.5,
                  "start": {"positions": [[SPACING * i, 0.0, 5.0] for i in range(agents)]}},
        "controller": {"response": "planar", "s_att": 3.0, "s_vis": 10.0, "drag": 0.75,
                       "target": {"kp": 0.2, "ki": 0.0, "kd": 0.9, "max": 1.0}},
        "sim": {"duration": 40.0},
        "flight": {"takeoff_altitude": 5.0, "max_speed": 2.0, "max_accel": 2.0,
                   "ground_hold_after": 5.0, "ground_land_after": 10.0, **flight},
        "steps": [
            HOLD_STEP,
            {"at": 8.0, "name": "target",
             "target": {"agents": "all", "position": [SPACING * (agents - 1) / 2, 12.0, 5.0]}},
            {"until": {"com_within": 2.0, "speed_below": 0.5, "timeout": 25.0},
             "name": "land", "land": {"agents": "all"}},
        ],
    }


@dataclass(frozen=True)
class Seen:
    """One status as the observer received it (world s)."""

    at: float
    status: Status


class Observer:
    """A silent node on the bus that records every status, and every pose as (world s, id,
    ENU position m, horizontal speed m/s)."""

    def __init__(self, rehearsal: Rehearsal) -> None:
        self.world = rehearsal.world
        self.origin = rehearsal.mission.origin
        session = rehearsal.bus.session("observer", rehearsal.world.node("observer"))
        self.history: dict[int, list[Seen]] = defaultdict(list)
        self.poses: list[tuple[float, int, np.ndarray, float]] = []
        session.declare_subscriber(keys.status_all(rehearsal.swarm), self._on_status)
        session.declare_subscriber(keys.pose_all(rehearsal.swarm), self._on_pose)

    def _on_status(self, sample: Sample) -> None:
        try:
            status = decode_status(sample.payload.to_bytes())
        except MessageError:
            return
        self.history[status.id].append(Seen(self.world.now, status))

    def _on_pose(self, sample: Sample) -> None:
        try:
            pose = decode_pose(sample.payload.to_bytes())
        except MessageError:
            return
        enu = np.array(geodetic_to_enu(pose.lat, pose.lon, pose.alt, self.origin), dtype=float)
        speed = float(np.hypot(pose.vel_ned[0], pose.vel_ned[1]))
        self.poses.append((self.world.now, pose.id, enu, speed))

    def since(self, agent_id: int, t0: float, t1: float = float("inf")) -> list[Seen]:
        return [s for s in self.history.get(agent_id, []) if t0 <= s.at <= t1]

    def first(self, agent_id: int, predicate: Callable[[Status], bool], since: float,
              what: str) -> Seen:
        """The first status after `since` that satisfies `predicate` (AssertionError: none)."""
        for seen in self.since(agent_id, since):
            if predicate(seen.status):
                return seen
        last = self.history[agent_id][-1] if self.history.get(agent_id) else None
        raise AssertionError(f"agent {agent_id}: no status with {what} after {since:.2f} s; "
                             f"last {last}")


class RehearsedFlight:
    """One mission rehearsed in `out` with faults, impairments and actions."""

    def __init__(self, out: Path, mission: dict[str, Any], faults: tuple[str, ...] = (),
                 actions: tuple[Action, ...] = (), seed: int = 0) -> None:
        text = yaml.safe_dump(mission, sort_keys=False)
        parsed = parse_mission(mission, f"{mission['name']}.yaml")
        self.rehearsal = Rehearsal(
            parsed, text, out, seed=seed, actions=actions,
            faults=tuple(parse_fault(f, parsed.agent_ids) for f in faults))
        self.observer = Observer(self.rehearsal)
        self.out = out
        self.summary: dict[str, Any] = {}

    def impair(self, nodes: tuple[str, ...], model: LinkModel) -> None:
        """Every link of `nodes` (both ways, with every other node) as `model`."""
        bus = self.rehearsal.bus
        names = [f"agent-{k}" for k in self.rehearsal.agents] + ["ground"]
        for a in nodes:
            for b in names:
                if a != b:
                    bus.links[(a, b)] = bus.links[(b, a)] = model

    def run(self) -> dict[str, Any]:
        self.summary = self.rehearsal.run()
        return self.summary

    @property
    def t0(self) -> float:
        """World time of mission time 0 (the swarm on)."""
        station = self.rehearsal.station
        assert station is not None and station.t0 is not None, "the swarm never went on"
        return station.t0

    def ground_log(self) -> str:
        return (self.out / "ground.log").read_text(errors="replace")

    def assert_safe(self, exits: dict[str, int | str] | None = None) -> None:
        """No pair below 3 m, every vehicle down and disarmed, every agent ended as in
        `exits` (default: 0, its own orderly end) and the ground station with 0."""
        summary = self.summary
        assert summary["pairs_below_3m"] == 0, summary["min_dmin"]
        for agent, v in summary["vehicles"].items():
            assert v["on_ground"] and not v["armed"], (agent, v)
        expected = {str(k): 0 for k in self.rehearsal.agents} | (exits or {})
        assert summary["agent_exit"] == expected, summary["agent_exit"]
        assert summary["exit_status"] == 0, summary["outcome"]
