"""The simulator with a world: obstacles and outsiders seen, measured and counted."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.sim.missions import make_mission, simulate
from visswarm_fly.core.obstacles import Sphere, Traffic, World, empty_obstacles
from visswarm_fly.core.params import ControllerConfig, ObservationConfig
from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.core.world import WorldController, WorldWatch, no_traffic
from visswarm_fly.rundir.layout import METRICS_COLUMNS, WORLD_METRICS_COLUMNS
from visswarm_fly.rundir.reading import read_table

SMALL = {"resolution": [61, 120]}  # a coarse picture: these tests are about the plumbing

WORLD: dict[str, Any] = {
    "obstacles": [
        {"cylinder": {"center": [25.0, 0.0], "radius": 0.5, "bottom": 0.0, "top": 30.0}},
        {"box": {"min": [-30.0, -5.0, 0.0], "max": [-20.0, 5.0, 8.0]}},
    ],
    "traffic": [
        {"id": 50, "radius": 1.0, "path": [[1.0, 0.0, 40.0, 10.0], [2.0, 0.0, 30.0, 10.0]]}
    ],
}


def _metrics(run_dir: Path) -> tuple[list[str], np.ndarray]:
    lines = (run_dir / "metrics.csv").read_text(encoding="ascii").splitlines()
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    return lines[0].split(","), rows


def test_without_a_world_the_files_keep_their_columns_and_keys(tmp_path: Path) -> None:
    outcome = simulate(tmp_path, make_mission(sim={"duration": 0.5}))
    header, _ = _metrics(outcome.out_dir)
    assert tuple(header) == METRICS_COLUMNS
    summary = json.loads((outcome.out_dir / "summary.json").read_text(encoding="utf-8"))
    assert not {"closest_obstacle", "closest_outsider", "contacts"} & set(summary)


def test_a_world_adds_its_columns_and_summary_keys(tmp_path: Path) -> None:
    mission = make_mission(world=WORLD, observation=SMALL, sim={"duration": 3.0})
    outcome = simulate(tmp_path, mission, plots=True)  # the plots read the wider metrics.csv
    header, rows = _metrics(outcome.out_dir)
    assert tuple(header) == METRICS_COLUMNS + WORLD_METRICS_COLUMNS
    t, obstacle, outsider, contacts = rows[:, 0], rows[:, 11], rows[:, 12], rows[:, 13]
    # At t = 0 the agents stand on the 2x2 grid of 6 m about (0, 0, 10): the nearest surface
    # is the box's face at x = -20 (17 m from the agents at x = -3, z 2 m above its roof).
    assert obstacle[0] == pytest.approx(math.hypot(17.0, 2.0), abs=1e-4)
    # The outsider is in the world from t = 1 s to t = 2 s only.
    present = (t >= 1.0 - 1e-9) & (t <= 2.0 + 1e-9)
    assert np.isnan(outsider[~present]).all() and np.isfinite(outsider[present]).all()
    trajectory = np.loadtxt(outcome.out_dir / "trajectory.csv", delimiter=",", skiprows=1)
    at_1s = trajectory[np.abs(trajectory[:, 0] - 1.0) < 1e-6, 2:5]
    nearest = np.linalg.norm(at_1s - (0.0, 40.0, 10.0), axis=1).min() - 1.0
    assert outsider[present][0] == pytest.approx(nearest, abs=1e-3)
    assert (contacts == 0).all()
    summary = outcome.summary
    assert summary["closest_obstacle"] == pytest.approx(np.nanmin(obstacle), abs=1e-4)
    assert summary["closest_outsider"] == pytest.approx(np.nanmin(outsider), abs=1e-4)
    assert summary["contacts"] == 0
    assert (outcome.out_dir / "metrics.png").exists()
    table = read_table(outcome.out_dir / "metrics.csv", METRICS_COLUMNS)
    assert table.shape == (len(rows), len(METRICS_COLUMNS))
    np.testing.assert_array_equal(table, rows[:, :11])


def test_a_world_run_is_deterministic(tmp_path: Path) -> None:
    mission = make_mission(
        world=WORLD, observation={**SMALL, "noise_std": 0.1}, sim={"duration": 1.5, "seed": 4},
        steps=[{"at": 0.0, "target": {"agents": "all", "position": [10.0, 0.0, 10.0]}}],
    )
    a = simulate(tmp_path, mission, "a").out_dir
    b = simulate(tmp_path, mission, "b").out_dir
    for name in ("trajectory.csv", "metrics.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes()


def _one_agent_toward(tmp_path: Path, classes: dict[str, Any], name: str) -> dict[str, Any]:
    """One agent flown at 3 m/s² toward a point behind a ball 1.5 m across its route."""
    mission = make_mission(
        swarm={"agents": 1, "radius": 0.5, "start": {"positions": [[0.0, 0.0, 10.0]]}},
        world={"obstacles": [{"sphere": {"center": [15.0, 0.0, 10.0], "radius": 1.5}}]},
        observation={**SMALL, "classes": classes},
        controller={"response": "planar", "target": {"kp": 0.5, "kd": 1.0, "max": 1.0}},
        sim={"duration": 25.0, "max_speed": 2.0},
        steps=[{"at": 0.0, "target": {"agents": [1], "position": [30.0, 0.3, 10.0]}}],
    )
    return simulate(tmp_path, mission, name).summary


def test_an_agent_sees_an_obstacle_and_a_blind_one_hits_it(tmp_path: Path) -> None:
    blind = _one_agent_toward(tmp_path, {"obstacle": None}, "blind")
    assert blind["contacts"] >= 1 and blind["closest_obstacle"] < 0.5
    seeing = _one_agent_toward(tmp_path, {"obstacle": {"law": "area", "s_rep": 40.0}}, "seeing")
    assert seeing["contacts"] == 0 and seeing["closest_obstacle"] > 0.5


def test_an_empty_world_controller_flies_as_the_swarm_controller() -> None:
    rng = np.random.default_rng(0)
    p = rng.uniform(-10.0, 10.0, size=(5, 3))
    v = rng.normal(size=(5, 3))
    psi = rng.uniform(-np.pi, np.pi, size=5)
    starts = np.arange(0, 21, 4, dtype=np.int64)  # each agent sees the other four
    others = np.concatenate([np.delete(p, i, axis=0) for i in range(5)])
    controller, observation = ControllerConfig(), ObservationConfig(resolution=(91, 180))
    plain = SwarmController(controller, observation, 5, 5.0, np.random.default_rng(1))
    world = WorldController(
        controller, observation, 5, 5.0, np.random.default_rng(1), empty_obstacles()
    )
    world.outsiders = no_traffic()
    for _ in range(3):
        a = plain.step(p, v, psi, others, starts, 1 / 30)
        b = world.step(p, v, psi, others, starts, 1 / 30)
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(world.seen_counts, plain.seen_counts)


def test_contacts_count_onsets_per_agent_and_object() -> None:
    world = World(
        obstacles=(Sphere(center=(0.0, 0.0, 0.0), radius=1.0),),
        traffic=(Traffic(id=9, radius=1.0, path=((0.0, 10.0, 0.0, 0.0), (3.0, 10.0, 0.0, 0.0))),),
    )
    watch = WorldWatch(world, agents=2, radius=0.5)
    rows = np.array([0, 1])
    ticks = [  # agent 0 near the sphere, agent 1 near the outsider (at x = 10)
        ((3.0, 0.0, 0.0), (13.0, 0.0, 0.0)),
        ((1.4, 0.0, 0.0), (11.4, 0.0, 0.0)),  # both touch: 2
        ((1.2, 0.0, 0.0), (11.2, 0.0, 0.0)),  # still touching: no new contact
        ((1.6, 0.0, 0.0), (12.0, 0.0, 0.0)),  # apart
        ((1.5, 0.0, 0.0), (11.0, 0.0, 0.0)),  # both again (touching at exactly R counts): 4
    ]
    counts = []
    for t, (a, b) in enumerate(ticks):
        watch.outsiders_at(float(t) * 0.5)
        watch.measure(np.array([a, b]), rows)
        counts.append(watch.contacts)
    assert counts == [0, 2, 2, 2, 4]
    assert watch.closest_obstacle == pytest.approx(0.2)
    assert watch.closest_outsider == pytest.approx(0.0)
    # The outsider leaves the world at t = 3 s: no longer measured, nothing to touch.
    watch.outsiders_at(3.5)
    obstacle, outsider = watch.measure(np.array([[5.0, 0.0, 0.0], [10.0, 0.0, 0.0]]), rows)
    assert obstacle == pytest.approx(4.0) and math.isnan(outsider)
    # An agent left out (on the ground) is not measured.
    obstacle, _ = watch.measure(np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]), np.array([1]))
    assert obstacle == pytest.approx(4.0) and watch.contacts == 4
    assert watch.summary() == {"closest_obstacle": 0.2, "closest_outsider": 0.0, "contacts": 4}


def test_more_agents_may_not_take_an_outsiders_id_nor_start_in_an_obstacle(tmp_path: Path) -> None:
    from visswarm_fly.errors import InputError
    from visswarm_fly.mission.fields import MissionError
    from visswarm_fly.sim.agent_count import with_agent_count
    from visswarm_fly.sim.runner import Simulation

    start = {"grid": {"shape": [2, 2, 1], "spacing": 6.0, "center": [0.0, 0.0, 10.0]}}
    mission = make_mission(world=WORLD, observation=SMALL)
    with pytest.raises(InputError, match=r"world\.traffic\[0\]\.id: 50 is a swarm agent's id"):
        with_agent_count(mission, 60, start)
    # 9 agents on the grid of 6 m about (0, 0, 10) reach x = 6: a pole 0.4 m from one of them
    pole = {"cylinder": {"center": [6.0, 6.8], "radius": 0.4, "top": 30.0}}
    crowded = with_agent_count(make_mission(world={"obstacles": [pole]}), 9, start)
    with pytest.raises(MissionError, match=r"swarm\.start: agent 9 starts within its radius"):
        Simulation(crowded, tmp_path / "run")
