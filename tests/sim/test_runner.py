"""The mission runner: determinism, limits, walls, goals, followers, range, land/takeoff."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.sim.missions import make_mission, simulate
from visswarm_fly.sim.runner import Simulation

CONTROL_HZ = 30


def _trajectory(run_dir: Path) -> np.ndarray:
    """trajectory.csv as (T, N, 8), rows t,id,x,y,z,vx,vy,vz."""
    data = np.loadtxt(run_dir / "trajectory.csv", delimiter=",", skiprows=1)
    n = len(np.unique(data[:, 1]))
    return data.reshape(-1, n, 8)


def test_same_seed_gives_a_byte_identical_trajectory(tmp_path: Path) -> None:
    mission = make_mission(
        observation={"noise_std": 0.1}, sim={"seed": 7, "duration": 2.0},
        swarm={"agents": 4, "start": {"grid": {"shape": [2, 2, 1], "spacing": 6.0}, "jitter": 0.5}},
    )
    a = simulate(tmp_path, mission, "a").out_dir / "trajectory.csv"
    b = simulate(tmp_path, mission, "b").out_dir / "trajectory.csv"
    assert a.read_bytes() == b.read_bytes()
    other = make_mission(
        observation={"noise_std": 0.1}, sim={"seed": 8, "duration": 2.0},
        swarm={"agents": 4, "start": {"grid": {"shape": [2, 2, 1], "spacing": 6.0}, "jitter": 0.5}},
    )
    c = simulate(tmp_path, other, "c").out_dir / "trajectory.csv"
    assert c.read_bytes() != a.read_bytes()


def test_rows_at_every_control_tick_for_every_agent(tmp_path: Path) -> None:
    outcome = simulate(tmp_path, make_mission(sim={"duration": 1.0}))
    traj = _trajectory(outcome.out_dir)
    assert traj.shape[:2] == (CONTROL_HZ + 1, 4)
    np.testing.assert_allclose(traj[:, 0, 0], np.arange(CONTROL_HZ + 1) / CONTROL_HZ, atol=1e-4)
    np.testing.assert_array_equal(traj[0, :, 1], [1, 2, 3, 4])
    metrics = np.loadtxt(outcome.out_dir / "metrics.csv", delimiter=",", skiprows=1)
    assert metrics.shape == (CONTROL_HZ + 1, 11)


def test_speed_and_acceleration_limits_hold(tmp_path: Path) -> None:
    # Leaders pulled hard toward a far target: the controller asks for more than the limits.
    mission = make_mission(
        controller={"response": "spherical", "target": {"kp": 5.0, "kd": 0.0, "max": 20.0}},
        sim={"duration": 6.0, "max_speed": 2.0, "max_accel": 1.5},
        steps=[{"at": 0.0, "target": {"agents": "all", "position": [200.0, 0.0, 10.0]}}],
    )
    traj = _trajectory(simulate(tmp_path, mission).out_dir)
    v = traj[:, :, 5:8]
    speed = np.linalg.norm(v, axis=2)
    assert speed.max() <= 2.0 + 1e-3
    assert speed.max() > 1.99  # the limit was reached, so the test can fail
    accel = np.linalg.norm(np.diff(v, axis=0), axis=2) * CONTROL_HZ
    assert accel.max() <= 1.5 + 1e-2
    assert accel.max() > 1.4


def test_walls_hold_agents_in_the_box(tmp_path: Path) -> None:
    walls = {"min": [-10.0, -10.0, 0.0], "max": [10.0, 10.0, 30.0], "reach": 2.0, "gain": 0.1}
    mission = make_mission(
        controller={"response": "spherical", "walls": walls},
        sim={"duration": 10.0},
        steps=[{"at": 0.0, "target": {"agents": "all", "direction": [1.0, 0.0, 0.0]}}],
    )
    outcome = simulate(tmp_path, mission)
    traj = _trajectory(outcome.out_dir)
    assert traj[:, :, 2].max() <= 10.0 + 1e-9
    assert traj[-1, :, 2].max() > 9.9  # pressed against the wall
    assert outcome.summary["wall_events"] >= 2


def test_a_small_shared_goal_reaches_its_target(tmp_path: Path) -> None:
    mission = make_mission(
        sim={"duration": 90.0},
        steps=[
            {"at": 0.0, "target": {"agents": "all", "position": [20.0, 10.0, 12.0]}},
            {"until": {"com_within": 0.5, "speed_below": 0.3, "timeout": 80.0},
             "target": {"agents": "all", "position": [20.0, 10.0, 12.0]}},
        ],
    )
    summary = simulate(tmp_path, mission).summary
    assert summary["steps_fired"][1]["how"] == "condition"
    assert np.linalg.norm(np.subtract(summary["final_com"], [20.0, 10.0, 12.0])) < 1.0
    assert summary["pairs_below_3m"] == 0


def test_followers_follow_their_leaders(tmp_path: Path) -> None:
    mission = make_mission(
        swarm={"agents": 9, "start": {"grid": {"shape": [3, 3, 1], "spacing": 6.0}}},
        controller={"response": "planar"},
        sim={"duration": 40.0},
        steps=[
            # swarm on gave everyone a target at its own position: followers first
            {"at": 0.0, "release": {"agents": "all"}},
            {"at": 0.0, "target": {"agents": [1, 9], "position": [30.0, 0.0, 10.0]}},
        ],
    )
    traj = _trajectory(simulate(tmp_path, mission).out_dir)
    followers = [k for k in range(9) if k not in (0, 8)]
    moved = traj[-1, followers, 2] - traj[0, followers, 2]
    assert moved.min() > 10.0  # every follower moved toward the leaders' target
    leaders_x = traj[-1, [0, 8], 2].mean()
    assert leaders_x > 20.0


def test_range_limit_drops_far_agents(tmp_path: Path) -> None:
    # Two agents 20 m apart: unlimited range, they attract each other; with a 15 m range
    # they never see each other and stay where they are.
    swarm = {"agents": 2, "start": {"positions": [[0.0, 0.0, 10.0], [20.0, 0.0, 10.0]]}}
    seen = simulate(tmp_path, make_mission(swarm=swarm, sim={"duration": 8.0}), "unlimited")
    blind = simulate(
        tmp_path,
        make_mission(swarm=swarm, observation={"range": 15.0}, sim={"duration": 8.0}),
        "ranged",
    )
    gap_seen = np.diff(_trajectory(seen.out_dir)[-1, :, 2])[0]
    gap_blind = np.diff(_trajectory(blind.out_dir)[-1, :, 2])[0]
    assert gap_seen < 19.0
    assert gap_blind == 20.0


def test_land_leaves_the_swarm_and_takeoff_climbs_back(tmp_path: Path) -> None:
    # The start is in the air (where the flight's prelude ends): a takeoff reaches only
    # agents on the ground, here 1 and 2 after they landed.
    mission = make_mission(
        sim={"duration": 70.0},
        steps=[
            {"at": 0.0, "takeoff": {"agents": "all", "altitude": 8.0}},  # nobody is on the ground
            {"at": 1.0, "land": {"agents": [1, 2]}},
            {"at": 16.0, "takeoff": {"agents": "all", "altitude": 8.0}},  # reaches 1 and 2
            {"at": 40.0, "land": {"agents": "all"}},
        ],
    )
    outcome = simulate(tmp_path, mission)
    traj = _trajectory(outcome.out_dir)
    np.testing.assert_allclose(traj[0, :, 4], 10.0)  # start in the air
    np.testing.assert_allclose(traj[CONTROL_HZ, :, 4], 10.0, atol=1e-6)  # the takeoff: no one
    vz = traj[:, :, 7]
    assert vz.max() <= 1.5 + 1e-3  # the fixed climb rate
    assert vz.max() > 1.4  # a climb happened
    assert vz.min() >= -1.0 - 1e-3  # the fixed descent rate
    at_14s = traj[14 * CONTROL_HZ]
    np.testing.assert_allclose(at_14s[:2, 4], 0.0)  # 1 and 2 landed
    np.testing.assert_allclose(at_14s[2:, 4], 10.0, atol=0.3)  # 3 and 4 still fly
    metrics = np.loadtxt(outcome.out_dir / "metrics.csv", delimiter=",", skiprows=1)
    # With only agents 3 and 4 drawn, the centre of mass is theirs.
    row = metrics[np.argmin(np.abs(metrics[:, 0] - 14.0))]
    np.testing.assert_allclose(row[8:11], at_14s[2:, 2:5].mean(axis=0), atol=1e-3)
    at_38s = traj[38 * CONTROL_HZ]
    np.testing.assert_allclose(at_38s[:2, 4], 8.0, atol=0.3)  # 1 and 2 climbed back
    assert outcome.summary["end"] == "landed"
    assert outcome.summary["sim_time"] < 70.0
    assert outcome.summary["refused"] == []


def test_swarm_off_brakes_to_a_hover(tmp_path: Path) -> None:
    mission = make_mission(
        sim={"duration": 20.0},
        steps=[
            {"at": 0.0, "target": {"agents": "all", "direction": [1.0, 0.0, 0.0]}},
            {"at": 8.0, "swarm": {"agents": "all", "state": "off"}},
        ],
    )
    traj = _trajectory(simulate(tmp_path, mission).out_dir)
    assert np.linalg.norm(traj[8 * CONTROL_HZ, :, 5:8], axis=1).min() > 0.5
    assert np.linalg.norm(traj[-1, :, 5:8], axis=1).max() < 0.05


def test_groups_with_their_own_configs_get_their_own_controllers(tmp_path: Path) -> None:
    mission = make_mission(
        sim={"duration": 6.0, "max_speed": 3.0},
        groups=[{"agents": [1, 2], "controller": {"drag": 0.5}, "sim": {"max_speed": 0.5}}],
        steps=[{"at": 0.0, "target": {"agents": "all", "direction": [0.0, 1.0, 0.0]}}],
    )
    simulation = Simulation(mission, tmp_path / "run", plots=False)
    assert [g.agents.tolist() for g in simulation.groups] == [[0, 1], [2, 3]]
    simulation.run()
    traj = _trajectory(tmp_path / "run")
    speed = np.linalg.norm(traj[:, :, 5:8], axis=2)
    assert speed[:, :2].max() <= 0.5 + 1e-3  # the group's own limit
    assert speed[:, 2:].max() > 2.0
