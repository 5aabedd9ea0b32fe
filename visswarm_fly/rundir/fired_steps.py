"""The fired mission steps of a summary.json (`steps_fired`), narrowed from its JSON.

Each entry is an object with the step's `index`, `time` (s, mission time), `how` and,
where it has them, `name`, `action` and the action's agents (`target`, `release`, `land`);
`rundir.reading.read_summary` checks that every entry is an object with a finite time.
"""

from __future__ import annotations

import math

from visswarm_fly.json_value import JsonObject


def fired_steps(summary: JsonObject) -> list[JsonObject]:
    """The `steps_fired` entries that are objects, in file order; [] when it has none."""
    steps = summary.get("steps_fired", [])
    return [step for step in steps if isinstance(step, dict)] if isinstance(steps, list) else []


def step_time(step: JsonObject) -> float:
    """A fired step's `time` (s, mission time); nan when it has no numeric one."""
    time = step.get("time")
    return float(time) if isinstance(time, int | float) else math.nan


__all__ = ["fired_steps", "step_time"]
