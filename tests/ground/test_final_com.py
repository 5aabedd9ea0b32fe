"""`final_com`: one definition for sim and flight, the centre of mass of every agent at the end
(its last known position), also when agents land one by one and leave the swarm's metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.sim.missions import make_mission, simulate
from visswarm_fly.rundir.writer import RunWriter


def test_flight_recording_with_agents_landing_one_by_one(tmp_path: Path) -> None:
    """As the ground station records: every pose in the trajectory, metrics only for the
    agents still in the air; agent 1 lands first, then 2, then 3."""
    ids = [1, 2, 3]
    with RunWriter(tmp_path, "m", ids) as writer:
        p = np.array([[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [12.0, 0.0, 10.0]])
        writer.record(0.0, ids, p, np.zeros((3, 3)))
        p[0] = [0.0, 0.0, 0.0]  # 1 landed: its pose still arrives, it left the swarm
        writer.add_trajectory(1.0, [1], p[:1], np.zeros((1, 3)))
        writer.add_trajectory(1.0, [2, 3], p[1:], np.zeros((2, 3)))
        writer.add_metrics(1.0, p[1:], np.zeros((2, 3)), ids=[2, 3])
        p[1] = [6.0, 3.0, 0.0]  # 2 landed
        writer.add_trajectory(2.0, ids, p, np.zeros((3, 3)))
        writer.add_metrics(2.0, p[2:], np.zeros((1, 3)), ids=[3])  # 3 alone in the swarm
        summary = writer.close(plots=False)
    np.testing.assert_allclose(summary["final_com"], [6.0, 1.0, 10.0 / 3], atol=1e-4)


def test_sim_with_agents_landing_one_by_one(tmp_path: Path) -> None:
    mission = make_mission(
        sim={"duration": 40.0},
        steps=[
            {"at": 1.0, "land": {"agents": [1]}},
            {"at": 8.0, "land": {"agents": [2]}},
            {"at": 15.0, "land": {"agents": [3]}},
            {"at": 22.0, "land": {"agents": [4]}},
        ],
    )
    outcome = simulate(tmp_path, mission)
    data = np.loadtxt(outcome.out_dir / "trajectory.csv", delimiter=",", skiprows=1)
    last = data[data[:, 0] == data[-1, 0]]
    assert len(last) == 4  # the sim writes every agent at every tick
    np.testing.assert_allclose(outcome.summary["final_com"], last[:, 2:5].mean(axis=0), atol=1e-3)
    assert outcome.summary["final_com"][2] < 0.5  # everyone on the ground, not one agent's height
