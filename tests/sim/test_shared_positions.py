"""The simulator's model of the shared positions: rate, delay, jitter, loss, compensation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.mission.schema import FadarConfig
from visswarm_fly.sim.runner import Simulation
from visswarm_fly.sim.shared_positions import SharedPositions

CONTROL_HZ = 30


def moving(config: FadarConfig, peer_timeout: float = 0.5) -> SharedPositions:
    """Two agents; both publish at t = 0, 0.1, 0.2, ... (phases set to 0 for exact times)."""
    shared = SharedPositions(config, np.zeros((2, 3)), np.zeros((2, 3)), CONTROL_HZ,
                             peer_timeout, seed=1)
    shared.next_publication[:] = 0.0
    return shared


def fly(shared: SharedPositions, until: float) -> None:
    """Agent 0 flies x = t at 1 m/s, agent 1 stands at (5, 0, 0); ticks up to `until` s."""
    while shared.ticks <= round(until * CONTROL_HZ):
        t = shared.ticks / CONTROL_HZ
        p = np.array([[t, 0.0, 0.0], [5.0, 0.0, 0.0]])
        v = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        shared.tick(p, v)


def test_a_delayed_pose_is_drawn_where_it_was_or_where_it_is_now() -> None:
    late = moving(FadarConfig(delay=0.2, compensate=False))
    fly(late, 0.5)  # the newest arrived by t = 0.5 was sent at 0.3
    assert late.stamp[0] == pytest.approx(0.3) and late.positions[0, 0] == pytest.approx(0.3)
    assert late.kept.tolist() == [True, True]
    now = moving(FadarConfig(delay=0.2, compensate=True))
    fly(now, 0.5)
    assert now.positions[0, 0] == pytest.approx(0.5)  # 0.3 + 1 m/s × 0.2 s
    np.testing.assert_allclose(now.positions[1], [5.0, 0.0, 0.0])


def test_the_rate_sets_how_old_a_pose_gets() -> None:
    shared = moving(FadarConfig(rate=5.0, compensate=False))  # no delay: a pose every 0.2 s
    ages = []
    for _ in range(12):
        t = shared.time
        fly(shared, t)
        ages.append(t - shared.stamp[0])
    np.testing.assert_allclose(np.array(ages) * CONTROL_HZ, [0, 1, 2, 3, 4, 5] * 2, atol=1e-9)


def test_beyond_the_horizon_a_neighbour_is_not_drawn() -> None:
    # Poses 0.4 s old on arrival: past the 0.3 s horizon, inside the shipped 0.5 s
    # peer_timeout (so the horizon, not the timeout, is what stops the drawing).
    shared = moving(FadarConfig(delay=0.4, compensate=True, horizon=0.3))
    fly(shared, 2.0)
    assert shared.kept.tolist() == [False, False]  # every pose is 0.4 s old when it arrives
    off = moving(FadarConfig(delay=0.4, compensate=False, horizon=0.3))
    fly(off, 2.0)
    assert off.kept.tolist() == [True, True] and off.positions[0, 0] == pytest.approx(1.6)


def test_lost_poses_let_the_peer_time_out() -> None:
    shared = moving(FadarConfig(loss=0.99, compensate=False), peer_timeout=0.5)
    fly(shared, 3.0)
    assert not shared.kept.any()  # seeded: nothing got through for 0.5 s
    assert shared.stamp.max() < 2.5


def test_jitter_never_draws_an_older_pose_after_a_newer_one() -> None:
    shared = moving(FadarConfig(delay=0.2, jitter=0.15, compensate=False))
    stamps = []
    for _ in range(150):
        fly(shared, shared.ticks / CONTROL_HZ)
        stamps.append(shared.stamp[0])
    assert np.all(np.diff(stamps) >= 0.0)
    assert len(set(np.round(np.diff(stamps), 6))) > 2  # the jitter shows


def test_dropped_agents_leave_the_neighbour_lists() -> None:
    shared = moving(FadarConfig(delay=0.1))
    shared.kept = np.array([True, False, True, False])
    neighbours = np.array([1, 2, 3, 0, 2], dtype=np.int64)  # agent 0 sees 1,2,3; agent 1 sees 0,2
    starts = np.array([0, 3, 5], dtype=np.int64)
    kept, new_starts = shared.keep(neighbours, starts)
    assert kept.tolist() == [2, 0, 2] and new_starts.tolist() == [0, 1, 3]


MISSION = Path(__file__).resolve().parents[2] / "mission" / "shared-goal.yaml"


def shared_goal(tmp_path: Path, name: str, fadar: dict[str, object] | None) -> tuple[float, float]:
    """The 25-agent shared-goal mission for 60 s: (min d_min m, std of d_avgmin m over its
    second half: how much the swarm breathes)."""
    data = yaml.safe_load(MISSION.read_text())
    data["sim"]["duration"] = 60.0
    if fadar is not None:
        data["observation"]["fadar"] = fadar
    simulation = Simulation(parse_mission(data, str(MISSION)), tmp_path / name, plots=False)
    assert (simulation.shared is None) == (fadar is None)
    outcome = simulation.run()
    metrics = np.genfromtxt(outcome.out_dir / "metrics.csv", delimiter=",", names=True)
    late = metrics["t"] > 30.0
    return float(outcome.summary["min_dmin"]), float(np.std(metrics["davgmin"][late]))


def test_delay_without_compensation_breaks_the_spacing_and_compensation_restores_it(
    tmp_path: Path,
) -> None:
    network = {"delay": 0.25, "jitter": 0.05, "loss": 0.1}
    clean_dmin, clean_spread = shared_goal(tmp_path, "clean", None)
    late_dmin, late_spread = shared_goal(tmp_path, "late", {**network, "compensate": False})
    fixed_dmin, fixed_spread = shared_goal(tmp_path, "fixed", {**network, "compensate": True})
    assert clean_dmin > 3.0 and fixed_dmin > 3.0  # the 3 m safety distance holds
    assert late_dmin < 3.0  # delayed positions: pairs come too close
    assert late_spread > 2.0 * clean_spread  # and the swarm oscillates
    assert fixed_spread < 1.5 * clean_spread


def test_the_ideal_settings_leave_the_simulator_as_it_was(tmp_path: Path) -> None:
    data = yaml.safe_load(MISSION.read_text())
    data["observation"]["fadar"] = {"rate": 10.0, "delay": 0.0, "compensate": False, "horizon": 0.1}
    assert Simulation(parse_mission(data, str(MISSION)), tmp_path / "a").shared is None


def test_a_silent_peer_is_drawn_where_it_was_last_heard_for_the_silent_hold() -> None:
    """As the neighbour table keeps a peer fallen silent (flight.silent_peer_hold): nothing
    arrives (loss 0.99), so after peer_timeout each agent is drawn where its newest pose put
    it, not moved, and after silent_hold not at all."""
    shared = SharedPositions(FadarConfig(loss=0.99, compensate=True), np.zeros((2, 3)),
                             np.zeros((2, 3)), CONTROL_HZ, 0.5, 1, silent_hold=2.0)
    shared.next_publication[:] = 0.0
    fly(shared, 1.0)
    assert shared.time - shared.received[0] > 0.5  # seeded: nothing arrived for 0.5 s
    assert shared.kept.tolist() == [True, True]
    np.testing.assert_allclose(shared.positions[0], shared.p[0])  # as heard, not moved
    fly(shared, 3.0)
    assert not shared.kept.any()


def test_second_order_draws_an_accelerating_agent_where_it_is() -> None:
    """Agent 0 accelerates at 1 m/s² along x; poses 0.3 s late. The acceleration comes from
    the last two arrivals, as the agent's table estimates it; `velocity` leaves it out."""

    def run(extrapolate: str) -> SharedPositions:
        shared = moving(FadarConfig(delay=0.3, extrapolate=extrapolate))
        while shared.ticks <= 30:  # to t = 1 s
            t = shared.ticks / CONTROL_HZ
            p = np.array([[0.5 * t * t, 0.0, 0.0], [5.0, 0.0, 0.0]])
            v = np.array([[t, 0.0, 0.0], [0.0, 0.0, 0.0]])
            shared.tick(p, v)
        return shared

    second, first = run("acceleration"), run("velocity")
    t = 30 / CONTROL_HZ
    np.testing.assert_allclose(second.a[0], [1.0, 0.0, 0.0], atol=1e-9)
    assert second.positions[0, 0] == pytest.approx(0.5 * t * t, abs=1e-9)
    assert first.positions[0, 0] == pytest.approx(0.5 * t * t - 0.5 * 0.3**2, abs=1e-9)
    np.testing.assert_allclose(second.positions[1], [5.0, 0.0, 0.0])
