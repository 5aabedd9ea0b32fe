"""Did the machine, not the software, decide a real-time flight? Checks on a flight's agent
logs (`<out>/logs/agent-*/*.jsonl`) for the flight harnesses (tests/parity, tests/faults):
a flight that the machine paused or starved flies again rather than failing a test whose
subject is the swarm's behaviour. Each returns why ("" = the machine was not seen to).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

PAUSE_S = 0.5  # s: the wall clock ran this far ahead of the monotonic clock at once
# s, p99 of the pose ages an agent drew (stamp to use): the missions simulate poses 0.03 ±
# 0.02 s on their way at 10 Hz (p99 about 0.15 s; a quiet machine flies 0.12-0.13 s); a
# starved machine's 0.41 s is another network than the one simulated (it flew 4.88 m).
POSE_AGE_P99 = 0.25
STALLED = "control loop stalled"  # the watchdog's reason when it braked and held


def _entries(out: Path) -> Iterator[tuple[str, dict[str, Any]]]:
    """(log file name, entry) for every JSON line of every agent log, in file order."""
    for path in sorted(out.glob("logs/agent-*/*.jsonl")):
        for line in path.read_text(errors="replace").splitlines():
            try:
                entry = json.loads(line)
            except ValueError:
                continue
            if isinstance(entry, dict):
                yield path.name, entry


def machine_paused(out: Path) -> str:
    """The whole machine was paused (a virtual machine's monotonic clock stops while it is,
    its wall clock does not: seen as a step in `t - mono` between two lines of an agent's
    log; a 1.2 s pause in the middle of a flight, every process frozen and the stub's
    physics then skipping ahead, is not a drone's flight)."""
    previous: dict[str, float] = {}
    for name, entry in _entries(out):
        try:
            offset = float(entry["t"]) - float(entry["mono"])
        except (KeyError, TypeError, ValueError):
            continue
        if name in previous and offset - previous[name] > PAUSE_S:
            return f"the machine was paused {offset - previous[name]:.1f} s ({name})"
        previous[name] = offset
    return ""


def machine_slow(out: Path, limit: float = POSE_AGE_P99) -> str:
    """An agent drew poses older than `limit` s at p99 (its run log's summary): the machine
    starved the flight into another network than the one the test is about."""
    for name, entry in _entries(out):
        try:
            age = float(entry["age_p99"]) if entry.get("event") == "summary" else 0.0
        except (KeyError, TypeError, ValueError):
            continue
        if age > limit:
            return f"poses {age:.2f} s old (p99, {name}) > {limit} s"
    return ""


def loop_stalled(out: Path) -> str:
    """An agent's watchdog found its event loop stalled past `flight.stall_timeout` (for a
    flight whose fault is not a stalled loop, a starved process: the stalled-loop reaction
    has its own test)."""
    for name, entry in _entries(out):
        reason = entry.get("reason")
        if isinstance(reason, str) and STALLED in reason:
            return f"{reason} ({name})"
    return ""


def machine_starved(out: Path, pose_age_p99: float | None = POSE_AGE_P99) -> str:
    """The first of: paused, an agent's loop stalled, poses older than `pose_age_p99` (None:
    not checked, for a flight that delays the poses on purpose)."""
    return (machine_paused(out) or loop_stalled(out)
            or (machine_slow(out, pose_age_p99) if pose_age_p99 is not None else ""))
