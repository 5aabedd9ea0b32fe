"""Every shipped mission runs (shortened where needed) and keeps every pair 3 m apart."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.sim.test_scenarios import SCENARIOS
from visswarm_fly.mission.loader import load_mission, replace_sim
from visswarm_fly.sim.runner import Simulation

MISSIONS = Path(__file__).resolve().parents[2] / "mission"

# mission file -> simulated seconds in the suite (None: the whole mission)
SHORTENED: dict[str, float | None] = {
    "no-goal-spherical.yaml": 40.0,
    "no-goal-planar.yaml": 60.0,
    "shared-goal.yaml": 70.0,  # both `until` steps fire on their condition
    "leaders-followers.yaml": 60.0,
    "emergent-flocking.yaml": 40.0,
    "blind-vertical.yaml": 40.0,
    "blind-uvdar.yaml": 40.0,
    "limited-range.yaml": 30.0,
    "large-swarm.yaml": 10.0,
    "demo.yaml": None,
}


def test_every_shipped_mission_is_in_the_suite() -> None:
    # The world scenarios run whole, with their bars and the 3 m, in test_scenarios.py.
    listed = [*SHORTENED, *(f"{name}.yaml" for name in SCENARIOS)]
    assert sorted(p.name for p in MISSIONS.glob("*.yaml")) == sorted(listed)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SHORTENED))
def test_mission_runs_safely(tmp_path: Path, name: str) -> None:
    mission = load_mission(MISSIONS / name)
    duration = SHORTENED[name]
    if duration is not None:
        mission = replace_sim(mission, duration=duration)
    summary = Simulation(mission, tmp_path / "run", plots=False).run().summary
    metrics = np.loadtxt(tmp_path / "run" / "metrics.csv", delimiter=",", skiprows=1)
    last_10s = metrics[metrics[:, 0] >= metrics[-1, 0] - 10.0]
    assert summary["pairs_below_3m"] == 0, summary["close_pairs"]
    assert summary["min_dmin"] is not None and summary["min_dmin"] >= 3.0
    assert not summary["interrupted"]
    if name.startswith(("no-goal", "blind", "limited")):
        assert last_10s[:, 7].max() < 0.3  # a lattice that stays nearly still (swarm speed)
        assert last_10s[:, 2].max() < 8.0  # and in one piece (d_avgmin)
    if name == "shared-goal.yaml":
        assert [s["how"] for s in summary["steps_fired"]] == ["at", "condition", "condition"]
    if name == "leaders-followers.yaml":
        assert metrics[-1, 8] > 25.0  # the whole swarm's centre of mass went east with 4 leaders
    if name == "emergent-flocking.yaml":
        assert last_10s[:, 3].mean() > 0.7  # flocking: polarized long after the kick-off
        assert last_10s[:, 7].mean() > 1.0
    if name == "demo.yaml":
        assert summary["end"] == "landed"  # took off, flew every step and landed
        assert [s["index"] for s in summary["steps_fired"]] == [0, 1, 2, 3, 4, 5]
        assert summary["sim_time"] < 180.0
