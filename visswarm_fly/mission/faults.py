"""Fault specs: what a rehearsal injects (`rehearse --fault SPEC`, or a mission's `faults:`).

Pure: a spec string in, a `Fault` out (ValueError naming the problem). Specs (T and D:
seconds of mission time, from swarm on):

- `kill:ID@T`: agent ID's process dies (SIGKILL: no shutdown). Its session's tokens go at
  once; its vehicle gets no setpoints, and its offboard-loss failsafe follows.
- `restart:ID@T`: the same, and a new agent process for ID starts at once.
- `freeze:ID@T+D`: agent ID does not run for D s (SIGSTOP). What is sent to it waits; its
  token lapses after Zenoh's lease if D is longer.
- `link:ID@T+D`: agent ID's autopilot link is cut for D s (no telemetry, no setpoints, no
  answers).
- `ground@T+D`: the ground station is cut off from every agent for D s.
- `partition:1,2/3,4,5@T+D`: no message between the groups for D s (the ground station
  reaches all).

`rehearsal.faults.FaultInjector` carries them out.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

KINDS = ("kill", "restart", "freeze", "link", "ground", "partition")
_NUMBER = r"(\d+(?:\.\d+)?)"
_SPEC = re.compile(
    rf"^(?:(kill|restart):(\d+)@{_NUMBER}|(freeze|link):(\d+)@{_NUMBER}\+{_NUMBER}"
    rf"|(ground)@{_NUMBER}\+{_NUMBER}|(partition):([\d,/]+)@{_NUMBER}\+{_NUMBER})$"
)


@dataclass(frozen=True)
class Fault:
    """One fault: `kind`, the agents it acts on (`groups` for a partition), when (`at`, s of
    mission time) and for how long (`duration`, s; 0 for kill and restart)."""

    spec: str
    kind: str
    agents: tuple[int, ...] = ()
    groups: tuple[tuple[int, ...], ...] = ()
    at: float = 0.0
    duration: float = 0.0


def parse_fault(spec: str, agent_ids: tuple[int, ...] | None = None) -> Fault:
    """One fault spec (see the module docstring); ValueError when it is not one."""
    m = _SPEC.match(spec.strip())
    if m is None:
        raise ValueError(
            f"{spec!r} is not a fault: kill:ID@T, restart:ID@T, freeze:ID@T+D, link:ID@T+D, "
            "ground@T+D or partition:1,2/3,4@T+D (T, D in seconds)"
        )
    g = m.groups()
    if g[0]:
        fault = Fault(spec, g[0], (int(g[1]),), at=float(g[2]))
    elif g[3]:
        fault = Fault(spec, g[3], (int(g[4]),), at=float(g[5]), duration=float(g[6]))
    elif g[7]:
        fault = Fault(spec, "ground", at=float(g[8]), duration=float(g[9]))
    else:
        groups = tuple(tuple(int(i) for i in part.split(",") if i) for part in g[11].split("/"))
        if len(groups) < 2 or any(not part for part in groups):
            raise ValueError(f"{spec!r}: a partition needs two or more groups of ids (1,2/3)")
        flat = [i for part in groups for i in part]
        if len(set(flat)) != len(flat):
            raise ValueError(f"{spec!r}: an agent is in two groups")
        fault = Fault(spec, "partition", tuple(flat), groups, float(g[12]), float(g[13]))
    if fault.kind in ("freeze", "link", "ground", "partition") and fault.duration <= 0.0:
        raise ValueError(f"{spec!r}: the duration D must be > 0")
    if agent_ids is not None:
        unknown = [i for i in fault.agents if i not in agent_ids]
        if unknown:
            raise ValueError(f"{spec!r}: agent {unknown[0]} is not in the mission")
    return fault


__all__ = ["KINDS", "Fault", "parse_fault"]
