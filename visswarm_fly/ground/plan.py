"""Pure decisions of the ground station: is the swarm ready, are we there, what an interrupt does.

What a mission step sends is the mission interpreter's (`mission.interpreter`).

No Zenoh and no clocks: `station.py` gathers the facts (statuses, poses) and asks here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from visswarm_fly.fadar.messages import Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.mission.schema import Mission

GROUND_STATES = frozenset({"idle"})
DONE_STATES = frozenset({"idle"})  # an agent that has landed is idle again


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


METRICS_HORIZON = 1.0  # s: a pose older than this (by its stamp) is taken where it was shared


def at_one_instant(
    poses: Sequence[Neighbour], wall: float, horizon: float = METRICS_HORIZON
) -> np.ndarray:
    """Where the agents of `poses` are at `wall` (unix s, this host's clock): each pose (ENU
    m) moved by its velocity (m/s) over its age, from its stamp (the sender's synchronised
    clock) to `wall`, up to `horizon` s (`fadar.compensation`, as an agent draws its
    neighbours). The station's metrics are of one instant, as the simulator's: on a loaded
    machine two agents' latest poses can be tenths of a second apart in age, and their
    distance then off by speed × that. (M, 3) float."""
    from visswarm_fly.fadar.compensation import compensate

    positions = [p.position for p in poses]
    velocities = [p.velocity for p in poses]
    return compensate(positions, velocities, [p.stamp for p in poses], wall, horizon).positions

