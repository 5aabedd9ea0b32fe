"""The numbers of a record the benches read (a run's summary, `SimOutcome.summary` or
summary.json; an event of a run log), narrowed from its values for their arithmetic."""

from __future__ import annotations

from collections.abc import Mapping


def number_at(record: Mapping[str, object], key: str) -> float:
    """`record[key]` as a float (KeyError when it is missing, TypeError unless a number)."""
    value = record[key]
    if not isinstance(value, int | float):
        raise TypeError(f"{key}: not a number: {value!r}")
    return float(value)


def step_times(summary: Mapping[str, object]) -> dict[str, float]:
    """Mission time (s) of each fired step of a run's summary, by its name (`steps_fired`)."""
    steps = summary["steps_fired"]
    if not isinstance(steps, list):
        raise TypeError(f"steps_fired: not a list: {steps!r}")
    return {str(step["name"]): number_at(step, "time") for step in steps}
