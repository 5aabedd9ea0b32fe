"""The rehearsal and the simulator agree: each parity mission of tests/parity rehearsed (the
agents', ground station's and vehicle model's own code, at the shipped timeouts) and
simulated with the stub's vehicle settings over five seeds, held to the same bounds as a
real flight (tests/parity/test_parity.py): the same steps in the same order, each within
2 s of the seeds'; min d_min and mean d_avgmin within 10 % of the seeds' range; the final
centre of mass within 1.5 m of a seed's; no refusal in either."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.parity import missions
from tests.parity.flights import simulate
from tests.parity.test_parity import FINAL_COM, METRIC_SHARE, SIM_SEEDS, STEP_TIME, _fired, _within
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.rehearsal.runner import Rehearsal

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

MISSIONS: dict[str, Callable[[], dict[str, Any]]] = {
    "demo": missions.demo,
    "leaders-followers": missions.leaders_followers,
    "no-goal": missions.no_goal,
}


def _shipped_timeouts(data: dict[str, Any]) -> dict[str, Any]:
    """The parity mission with the flight timeouts it ships with (a rehearsal needs no
    allowance for a loaded machine)."""
    data = copy.deepcopy(data)
    for key in missions.LOADED_MACHINE:
        data["flight"].pop(key, None)
    return data


@pytest.mark.parametrize("name", sorted(MISSIONS))
def test_the_rehearsal_flies_what_the_simulator_simulated(tmp_path: Path, name: str) -> None:
    data = _shipped_timeouts(MISSIONS[name]())
    sims = [simulate({**data, "sim": {**data["sim"], "seed": seed}}, tmp_path / f"sim-{seed}")
            for seed in SIM_SEEDS]  # fmt: skip
    text = yaml.safe_dump(data, sort_keys=False)
    rehearsed = Rehearsal(parse_mission(data, f"{name}.yaml"), text, tmp_path / "rehearsal").run()
    report = (f"{name}: rehearsal {_fired(rehearsed)} min d_min {rehearsed['min_dmin']} "
              f"mean d_avgmin {rehearsed['mean_davgmin']} final COM {rehearsed['final_com']}; "
              f"seeds {[(s['min_dmin'], s['mean_davgmin'], s['final_com']) for s in sims]} "
              f"last steps {[_fired(s)[-1] for s in sims]}")  # fmt: skip
    assert rehearsed["outcome"] == "completed" and rehearsed["refused"] == [], report
    steps = _fired(rehearsed)
    for sim in sims:
        assert sim["refused"] == [], report
        assert [s[:2] for s in _fired(sim)] == [s[:2] for s in steps], report
    for k, (index, _, t) in enumerate(steps):
        times = [_fired(sim)[k][2] for sim in sims]
        assert min(times) - STEP_TIME <= t <= max(times) + STEP_TIME, f"step {index}: {report}"
    for key in ("min_dmin", "mean_davgmin"):
        assert _within(rehearsed[key], [sim[key] for sim in sims], METRIC_SHARE), report
    nearest = min(math.dist(rehearsed["final_com"], sim["final_com"]) for sim in sims)
    assert nearest <= FINAL_COM, report
