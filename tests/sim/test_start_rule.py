"""The start rule, flown the plainest way the model's scenarios read: at mission time 0
(swarm on) an agent that no step has given a target has none, it is a follower; holding
in place is something a mission says (`target: {position: here}`)."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tests.sim.missions import simulate
from visswarm_fly.mission.loader import load_mission, parse_mission, replace_sim

MISSIONS = Path(__file__).resolve().parents[2] / "mission"
GRID_5X5 = {"grid": {"shape": [5, 5, 1], "spacing": 6.0, "center": [0.0, 0.0, 10.0]}}
GOAL = [60.0, 0.0, 10.0]


def _plain(name: str, steps: list[dict[str, Any]], **sections: Any) -> dict[str, Any]:
    """25 agents on a 5x5 planar grid, the model's default gains, 120 s, `steps` alone."""
    return {"name": name, "swarm": {"agents": 25, "radius": 0.5, "start": copy.deepcopy(GRID_5X5)},
            "controller": {"response": "planar"}, "sim": {"duration": 120.0},
            "steps": steps, **sections}


def _metrics(run: Path) -> np.ndarray:
    return np.loadtxt(run / "metrics.csv", delimiter=",", skiprows=1)


@pytest.mark.slow
def test_four_leaders_pull_the_plain_swarm_to_their_goal(tmp_path: Path) -> None:
    data = _plain("plain-leaders", [{"at": 0.0, "target": {"agents": [7, 9, 17, 19],
                                                            "position": GOAL}}])
    summary = simulate(tmp_path, parse_mission(data, "plain.yaml")).summary
    metrics = _metrics(tmp_path / "run")
    assert metrics[:, 7].max() >= 1.0  # peak swarm speed, m/s
    assert math.dist(summary["final_com"], GOAL) <= 10.0  # the centre of mass at the goal
    assert summary["pairs_below_3m"] == 0 and summary["min_dmin"] >= 3.0


@pytest.mark.slow
def test_a_shared_goal_moves_the_plain_swarm_as_one_body(tmp_path: Path) -> None:
    data = _plain("plain-shared", [{"at": 0.0, "target": {"agents": "all", "position": GOAL}}])
    summary = simulate(tmp_path, parse_mission(data, "plain.yaml")).summary
    assert math.dist(summary["final_com"], GOAL) <= 2.0
    assert summary["pairs_below_3m"] == 0


def _displacements(run: Path) -> np.ndarray:
    """How far each agent ended from where it started, m."""
    rows = np.loadtxt(run / "trajectory.csv", delimiter=",", skiprows=1)
    first, last = rows[rows[:, 0] == rows[0, 0]], rows[rows[:, 0] == rows[-1, 0]]
    return np.asarray(np.linalg.norm(last[:, 2:5] - first[:, 2:5], axis=1))


@pytest.mark.slow
def test_a_plain_no_goal_swarm_forms_its_lattice_from_a_start_that_is_not_one(
    tmp_path: Path,
) -> None:
    # 9 m apart: half as far again as the lattice's spacing; attraction closes it up.
    start = {"grid": {"shape": [5, 5, 1], "spacing": 9.0, "center": [0.0, 0.0, 10.0]},
             "jitter": 0.5}
    data = _plain("plain-no-goal", [], observation={"noise_std": 0.02})
    data["swarm"]["start"] = start
    simulate(tmp_path, parse_mission(data, "plain.yaml"))
    metrics = _metrics(tmp_path / "run")
    first, last_10s = metrics[0], metrics[metrics[:, 0] >= metrics[-1, 0] - 10.0]
    assert first[2] > 8.0  # d_avgmin at the start: the 9 m grid
    assert last_10s[:, 2].min() > 4.5 and last_10s[:, 2].max() < 6.5  # closed up: a lattice
    assert last_10s[:, 7].max() < 0.3  # that stays nearly still
    assert metrics[:, 1].min() > 2.0  # and never touched (2 radii are 1 m)


def test_the_same_file_with_an_explicit_hold_holds_and_without_it_follows(
    tmp_path: Path,
) -> None:
    """The previous contract form (no step: every agent used to hold its start) and the
    same file with an explicit hold give the two documented behaviours: followers drawn by
    sight alone, and agents held at their start by the target PID."""
    base = _plain("form", [], sim={"duration": 30.0})
    base["swarm"] = {"agents": 9, "radius": 0.5, "start": {
        "grid": {"shape": [3, 3, 1], "spacing": 6.0, "center": [0.0, 0.0, 10.0]}}}
    hold = copy.deepcopy(base)
    hold["steps"] = [{"at": 0.0, "target": {"agents": "all", "position": "here"}}]
    followers = simulate(tmp_path, parse_mission(base, "f.yaml"), "followers")
    held = simulate(tmp_path, parse_mission(hold, "h.yaml"), "held")
    assert followers.summary["refused"] == held.summary["refused"] == []
    assert _displacements(tmp_path / "followers").max() > 3.0  # the lattice spreads them
    assert _displacements(tmp_path / "held").max() < 2.0  # the target PID holds each


@pytest.mark.parametrize("name", ["no-goal-planar", "leaders-followers", "limited-range"])
def test_a_bundled_mission_with_or_without_a_first_release_flies_the_same(
    tmp_path: Path, name: str
) -> None:
    """The first `release: {agents: all}` that bundled missions used to carry is a no-op."""
    mission = replace_sim(load_mission(MISSIONS / f"{name}.yaml"), duration=8.0)
    data = yaml.safe_load((MISSIONS / f"{name}.yaml").read_text(encoding="utf-8"))
    data.setdefault("sim", {})["duration"] = 8.0
    data["steps"] = [{"at": 0.0, "name": "followers", "release": {"agents": "all"}},
                     *(data.get("steps") or [])]
    simulate(tmp_path, mission, "as-shipped")
    simulate(tmp_path, parse_mission(data, f"{name}.yaml"), "released")
    for part in ("trajectory.csv", "metrics.csv"):
        shipped = (tmp_path / "as-shipped" / part).read_bytes()
        assert shipped == (tmp_path / "released" / part).read_bytes(), part
