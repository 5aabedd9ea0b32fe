"""Pure decisions of the ground station: is the swarm ready, what does a step send, are we there.

No Zenoh and no clocks: `station.py` gathers the facts (statuses, poses) and asks here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from visswarm_fly.fadar.messages import Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.mission.schema import (
    Action,
    LandAction,
    Mission,
    ReleaseAction,
    SpeedAction,
    SwarmAction,
    TakeoffAction,
    TargetAction,
)

GROUND_STATES = frozenset({"idle"})
DONE_STATES = frozenset({"idle"})  # an agent that has landed is idle again


@dataclass(frozen=True)
class Send:
    """One command of `kind` with `fields` for `agents`."""

    kind: str
    agents: tuple[int, ...]
    fields: Mapping[str, Any]


def readiness_problems(
    mission: Mission, alive: set[int], statuses: Mapping[int, Status | None]
) -> list[str]:
    """Why the swarm may not take off yet (empty: ready).

    Every mission agent must hold its liveliness token, report a fresh status, stand idle
    on the ground and fly with the mission's settings (`settings_hash`): agents that
    disagree are never taken off together.
    """
    problems = []
    for agent_id in mission.agent_ids:
        status = statuses.get(agent_id)
        if agent_id not in alive:
            problems.append(f"agent {agent_id}: not alive")
        elif status is None:
            problems.append(f"agent {agent_id}: no status")
        elif status.settings_hash != mission.settings_hash(agent_id):
            have = status.settings_hash or "none"
            problems.append(
                f"agent {agent_id}: settings {have} != mission {mission.settings_hash(agent_id)}"
            )
        elif status.state not in GROUND_STATES:
            problems.append(f"agent {agent_id}: state {status.state}, not on the ground")
    return problems


def state_problems(
    agent_ids: Sequence[int], statuses: Mapping[int, Status | None], wanted: frozenset[str]
) -> list[str]:
    """Agents whose (fresh) status is not one of `wanted` states."""
    problems = []
    for agent_id in agent_ids:
        status = statuses.get(agent_id)
        if status is None:
            problems.append(f"agent {agent_id}: no status")
        elif status.state not in wanted:
            detail = f" ({status.last_error})" if status.last_error else ""
            problems.append(f"agent {agent_id}: {status.state}{detail}")
    return problems


def start_problems(
    mission: Mission, poses: Mapping[int, Neighbour | None], tolerance: float, max_speed: float
) -> list[str]:
    """Agents not yet within `tolerance` m of their start position and slower than `max_speed`."""
    problems = []
    for agent_id, start in zip(mission.agent_ids, mission.swarm.start_positions, strict=True):
        pose = poses.get(agent_id)
        if pose is None:
            problems.append(f"agent {agent_id}: no pose")
            continue
        distance = float(np.linalg.norm(np.subtract(pose.position, start)))
        speed = float(np.linalg.norm(pose.velocity))
        if distance > tolerance or speed > max_speed:
            problems.append(f"agent {agent_id}: {distance:.1f} m from start at {speed:.1f} m/s")
    return problems


def sends_for(action: Action, airborne: set[int]) -> list[Send]:
    """The commands one mission step sends.

    A `takeoff` step only reaches agents still on the ground (the ground station has taken
    the swarm off before mission time 0, as `start` positions are after take-off).
    """
    agents = action.agents
    if isinstance(action, TargetAction):
        if action.position is not None:
            return [Send("target", agents, {"position": tuple(action.position)})]
        return [Send("direction", agents, {"direction": tuple(action.direction or (1, 0, 0))})]
    if isinstance(action, ReleaseAction):
        return [Send("release", agents, {})]
    if isinstance(action, SpeedAction):
        fields: dict[str, Any] = {"on": action.on}
        if action.target is not None:
            fields["speed"] = action.target
        return [Send("speed", agents, fields)]
    if isinstance(action, SwarmAction):
        return [Send("swarm", agents, {"on": action.on})]
    if isinstance(action, TakeoffAction):
        grounded = tuple(a for a in agents if a not in airborne)
        return [Send("takeoff", grounded, {"altitude": action.altitude})] if grounded else []
    assert isinstance(action, LandAction)
    return [Send("land", agents, {})]


def interrupt_reaction(*, can_ask: bool, first: bool, asking: bool, leaving: bool) -> str:
    """What one Ctrl-C / SIGTERM does to `mission run`:

    - "leave now": it is already leaving (land was commanded): leave at once;
    - "land now": it is asking land-or-hold: land everyone and leave at once;
    - "ask": the first Ctrl-C on a terminal (`can_ask`): pause and ask land or hold;
    - "land": otherwise (SIGTERM, off a terminal, after a hold): land everyone, watch the
      landing for the grace period, write the run directory, leave.
    """
    if leaving:
        return "leave now"
    if asking:
        return "land now"
    if can_ask and first:
        return "ask"
    return "land"


def swarm_state(
    poses: Sequence[Neighbour],
) -> tuple[np.ndarray | None, float | None]:
    """(centre of mass, swarm speed) of the given poses, (None, None) without any."""
    from visswarm_fly.core import metrics

    if not poses:
        return None, None
    positions = np.array([p.position for p in poses], dtype=float)
    velocities = np.array([p.velocity for p in poses], dtype=float)
    return metrics.centre_of_mass(positions), float(metrics.swarm_speed(velocities))
