"""Typed snapshots of the swarm for the dashboard (what the page shows, nothing more).

Positions local ENU (m), ages in seconds, battery in % (None: not reported). The JSON
(`as_json`) has every text through `textsafe.printable`, keys too: the page sets it with
`textContent` only, and no control character reaches it either.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from visswarm_fly.textsafe import printable


@dataclass(frozen=True)
class AgentSnapshot:
    id: int
    state: str  # the agent's lifecycle state, "?" without a fresh status
    flight_mode: str  # the autopilot's ("OFFBOARD", "HOLD", ...)
    offboard: bool
    armed: bool
    in_air: bool
    leader: bool  # has a target
    fix: int | None  # MAVLink GPS_FIX_TYPE of its last pose
    battery: float | None
    position: tuple[float, float, float] | None  # from its last pose, else its status
    link_age: float | None  # s since anything was heard from it
    pose_age: float | None  # s since its last pose
    dropped: dict[str, int]  # its drop counters by reason
    last_error: str
    key_in_use_twice: bool = False  # its key heard from two processes at once (revoke it)


@dataclass(frozen=True)
class StepSnapshot:
    index: int
    name: str
    action: str  # "target", "release", "land", ...
    status: str  # "fired", "running" (the last fired), "next", "waiting"


@dataclass(frozen=True)
class Snapshot:
    mission: str
    phase: str
    t: float  # mission time, s (0 before swarm on)
    paused: bool
    radius: float  # m, sphere radius
    agents: tuple[AgentSnapshot, ...]
    steps: tuple[StepSnapshot, ...]
    events: tuple[str, ...]  # the station's last event lines
    ground_dropped: dict[str, int]


def step_statuses(count: int, next_index: int) -> list[str]:
    """The status of each of `count` steps when `next_index` steps have fired."""
    out = []
    for k in range(count):
        if k < next_index - 1:
            out.append("fired")
        elif k == next_index - 1:
            out.append("running")
        elif k == next_index:
            out.append("next")
        else:
            out.append("waiting")
    return out


def _shown(value: Any) -> Any:
    """nan / inf as None (the page's JSON has no NaN); text through `printable`."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, str):
        return printable(value)
    if isinstance(value, list | tuple):
        return [_shown(v) for v in value]
    if isinstance(value, dict):
        return {_shown(k): _shown(v) for k, v in value.items()}
    return value


def as_json(snapshot: Snapshot) -> dict[str, Any]:
    data: dict[str, Any] = _shown(asdict(snapshot))
    return data


__all__ = ["AgentSnapshot", "Snapshot", "StepSnapshot", "as_json", "step_statuses"]
