"""The bundled world scenarios, whole, at their shipped settings (seed, duration, the class
defaults): what each is for, and that it does it.

Each also keeps every pair 3 m apart, as every bundled mission must.

- forest: all 25 agents through 25 poles to the goal (centre of mass within 5 m of it at
  the end, every agent past the last row of poles), no contact;
- crossing: an outsider crosses the hovering swarm: no agent's centre within 2 m of its
  surface (`closest_outsider`), no contact, the swarm back about its goal;
- gap: 16 agents through a 14 m gap between two buildings, no contact, every agent past
  the buildings and the centre of mass at the goal.

Each runs once on its own seed (deterministic: the run's one Generator); CPU about 7 s
(forest), 5 s (gap) and 3 s (crossing).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from visswarm_fly.mission.loader import load_mission
from visswarm_fly.sim.runner import Simulation

MISSIONS = Path(__file__).resolve().parents[2] / "mission"
GOAL = {"forest": (90.0, 0.0, 10.0), "gap": (90.0, 0.0, 10.0), "crossing": (0.0, 0.0, 15.0)}
SCENARIOS = tuple(GOAL)  # the bundled missions with a world


def _run(tmp_path: Path, name: str) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
    """(summary, metrics rows, the agents' last positions (N, 3)) of the whole mission."""
    mission = load_mission(MISSIONS / f"{name}.yaml")
    summary = Simulation(mission, tmp_path / "run", plots=False).run().summary
    metrics = np.loadtxt(tmp_path / "run" / "metrics.csv", delimiter=",", skiprows=1)
    trajectory = np.loadtxt(tmp_path / "run" / "trajectory.csv", delimiter=",", skiprows=1)
    last = trajectory[trajectory[:, 0] == trajectory[-1, 0]]
    assert len(last) == mission.swarm.agents
    assert summary["sim_time"] == pytest.approx(mission.sim.duration)
    # As every bundled mission: no pair ever below 3 m (tests/sim/test_missions.py).
    assert summary["pairs_below_3m"] == 0, summary["close_pairs"]
    assert summary["min_dmin"] is not None and summary["min_dmin"] >= 3.0
    assert not summary["interrupted"]
    return summary, metrics, last[:, 2:5]


def _com_to_goal(metrics: np.ndarray, name: str) -> float:
    return float(np.linalg.norm(metrics[-1, 8:11] - np.array(GOAL[name])))


@pytest.mark.slow
def test_the_forest_takes_every_agent_to_the_goal_without_a_contact(tmp_path: Path) -> None:
    summary, metrics, last = _run(tmp_path, "forest")
    assert summary["contacts"] == 0
    assert summary["closest_obstacle"] > 0.5  # never within its radius of a pole
    assert _com_to_goal(metrics, "forest") < 5.0
    assert last[:, 0].min() > 70.3  # every agent past the last row of poles


@pytest.mark.slow
def test_the_crossing_outsider_passes_no_agent_within_2_m(tmp_path: Path) -> None:
    summary, metrics, _ = _run(tmp_path, "crossing")
    assert summary["closest_outsider"] is not None and summary["closest_outsider"] >= 2.0
    assert summary["contacts"] == 0
    assert summary["closest_obstacle"] is None  # no obstacle in this world
    assert _com_to_goal(metrics, "crossing") < 5.0  # back about its goal after


@pytest.mark.slow
def test_the_gap_takes_every_agent_through_without_a_contact(tmp_path: Path) -> None:
    summary, metrics, last = _run(tmp_path, "gap")
    assert summary["contacts"] == 0
    assert summary["closest_obstacle"] > 0.5
    assert last[:, 0].min() > 50.0  # past the buildings' far faces
    assert _com_to_goal(metrics, "gap") < 5.0
