"""The parity bounds: what "flies what was simulated" means, one place for every pair
(a real flight and its rehearsal, a rehearsal and the simulator).

A run's summary (`summary.json`) against the summaries of the reference over `SEEDS`
(one seed's figure is one sample of the reference's answer: the seed draws the poses'
jitter, and each agent's pose phase in the simulator, each vehicle's telemetry phase against
its agent's control tick in a rehearsal): the same steps in the same order, each within
`STEP_TIME` s of the seeds' range; min d_min and mean d_avgmin each within its
`METRIC_SHARE` of the seeds' range; the final centre of mass within `FINAL_COM` m of a
seed's; no refusal.

How wide, measured (`python -m tests.parity.calibrate --out DIR [FLIGHT_SUMMARY...]`: the
demo rehearsed over 45 seeds, and its real flight from 11 suite runs): the step fired on its
condition last (`land`, once the swarm settled on home) comes at 68.7-72.9 s over the seeds
and 70.0-74.1 s over the flights, while five seeds cover about 2.5 s of it; min d_min (the
closest pass, one instant of the flight) spans 4.16-6.00 m over the seeds, mean d_avgmin
6.74-6.88 m. With the bounds below, a seed against five random others fails in 34 of
20 000 draws (all on the one seed whose closest pass was 4.16 m), a flight in 3 of 20 000;
against the fixed `SEEDS`, none of the other 40 seeds and none of the 11 flights fails.
"""

from __future__ import annotations

import math
import statistics
from typing import Any

STEP_TIME = 3.0  # s
METRIC_SHARE = {"min_dmin": 0.25, "mean_davgmin": 0.10}
FINAL_COM = 1.5  # m
SEEDS = (0, 1, 2, 3, 4)
CANDIDATE_SEEDS = (0, 1, 2)  # a rehearsal's own seeds, against the simulator's


def fired(summary: dict[str, Any]) -> list[tuple[int, str, float]]:
    """(index, name, mission time s) of every step fired."""
    return [(s["index"], s.get("name", ""), s["time"]) for s in summary["steps_fired"]]


def within(value: float, references: list[float], share: float) -> bool:
    """`value` within `share` of the range of the references."""
    return (1.0 - share) * min(references) <= value <= (1.0 + share) * max(references)


def report(name: str, run: dict[str, Any], references: list[dict[str, Any]]) -> str:
    """One line saying both sides' figures (a failed assertion's message)."""
    seeds = [(r["min_dmin"], r["mean_davgmin"], r["final_com"]) for r in references]
    return (f"{name}: steps {fired(run)}; min d_min {run['min_dmin']} mean d_avgmin "
            f"{run['mean_davgmin']} final COM {run['final_com']} outcome {run['outcome']} "
            f"errors {run.get('agent_errors')}; reference (min d_min, mean d_avgmin, final "
            f"COM) {seeds}, steps {[fired(r) for r in references]}")


def assert_parity(name: str, run: dict[str, Any], references: list[dict[str, Any]]) -> None:
    """`run` flies what `references` flew, within the bounds above."""
    why = report(name, run, references)
    assert run["outcome"] == "completed" and run["refused"] == [], why
    steps = fired(run)
    for reference in references:
        assert reference["refused"] == [], why
        assert [s[:2] for s in fired(reference)] == [s[:2] for s in steps], why
    for k, (index, _, t) in enumerate(steps):
        times = [fired(r)[k][2] for r in references]
        assert min(times) - STEP_TIME <= t <= max(times) + STEP_TIME, f"step {index}: {why}"
    for key in ("min_dmin", "mean_davgmin"):
        assert within(run[key], [r[key] for r in references], METRIC_SHARE[key]), f"{key}: {why}"
    nearest = min(math.dist(run["final_com"], r["final_com"]) for r in references)
    assert nearest <= FINAL_COM, f"final COM {nearest:.2f} m off: {why}"


def median_run(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One summary standing for several seeds of the same run: each step fired at its
    median time, the median of each distance figure and of each final-COM coordinate (the
    steps, outcome and refusals must be the same in all of them)."""
    first = runs[0]
    for run in runs:
        assert [s[:2] for s in fired(run)] == [s[:2] for s in fired(first)], report(
            "seeds disagree on the steps", run, runs)
        assert run["outcome"] == first["outcome"] and run["refused"] == first["refused"]
    steps = [{**step, "time": statistics.median(r["steps_fired"][k]["time"] for r in runs)}
             for k, step in enumerate(first["steps_fired"])]
    return {**first, "steps_fired": steps,
            **{key: statistics.median(r[key] for r in runs)
               for key in ("min_dmin", "mean_davgmin")},
            "final_com": [statistics.median(r["final_com"][i] for r in runs) for i in range(3)]}
