"""The point-mass physics: Euler integration, speed and acceleration limits, hard planes."""

from __future__ import annotations

import numpy as np

from visswarm_fly.sim.physics import PointMasses


def _masses(n: int = 1, speed: float = 5.0, accel: float = 5.0, **walls: np.ndarray) -> PointMasses:
    return PointMasses(
        np.tile([0.0, 0.0, 10.0], (n, 1)), np.full(n, speed), np.full(n, accel), **walls
    )


def test_euler_step_of_a_constant_acceleration() -> None:
    body = _masses()
    body.advance(np.array([[1.0, 0.0, 0.0]]), np.array([True]), 4, 0.25, np.zeros(1))
    # explicit Euler: v_k = k a dt, p += v_k dt -> p = a dt² (1+2+3+4)
    np.testing.assert_allclose(body.v[0], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(body.p[0], [0.625, 0.0, 10.0])


def test_acceleration_and_speed_are_clipped_per_agent() -> None:
    body = PointMasses(
        np.tile([0.0, 0.0, 10.0], (2, 1)), np.array([2.0, 50.0]), np.array([1.0, 3.0])
    )
    command = np.array([[0.0, 30.0, 40.0], [0.0, 30.0, 40.0]])  # |a| = 50 m/s²
    body.advance(command, np.ones(2, dtype=bool), 1, 0.1, np.zeros(2))
    np.testing.assert_allclose(np.linalg.norm(body.v, axis=1), [0.1, 0.3])  # |a| dt, clipped
    for _ in range(100):
        body.advance(command, np.ones(2, dtype=bool), 12, 0.1, np.zeros(2))
    speeds = np.linalg.norm(body.v, axis=1)
    assert speeds[0] <= 2.0 + 1e-12
    np.testing.assert_allclose(body.v[0] / speeds[0], [0.0, 0.6, 0.8])  # direction kept


def test_agents_not_moving_stay_put() -> None:
    body = _masses(2)
    body.advance(np.ones((2, 3)), np.array([True, False]), 4, 0.1, np.ones(2))
    np.testing.assert_array_equal(body.p[1], [0.0, 0.0, 10.0])
    assert body.heading[1] == 0.0 and body.heading[0] > 0.0


def test_wall_plane_holds_an_agent_and_counts_the_event() -> None:
    body = _masses(walls_lo=np.array([[-5.0, -5.0, 0.0]]), walls_hi=np.array([[2.0, 5.0, 20.0]]))
    push = np.array([[5.0, 0.0, 0.0]])
    for _ in range(60):
        body.advance(push, np.array([True]), 4, 1 / 120, np.zeros(1))
    assert body.p[0, 0] == 2.0
    assert body.v[0, 0] == 0.0
    assert body.wall_events[0] == 1  # held on the plane: one arrival, not one per substep
    body.advance(-push, np.array([True]), 30, 1 / 120, np.zeros(1))  # leaves the wall
    for _ in range(60):
        body.advance(push, np.array([True]), 4, 1 / 120, np.zeros(1))
    assert body.wall_events[0] == 2


def test_ground_holds_without_a_wall_event() -> None:
    body = _masses()
    for _ in range(200):
        body.advance(np.array([[0.0, 0.0, -5.0]]), np.array([True]), 4, 1 / 120, np.zeros(1))
    assert body.p[0, 2] == 0.0 and body.v[0, 2] == 0.0
    assert body.wall_events[0] == 0


def test_heading_integrates_the_heading_rate() -> None:
    body = _masses()
    body.advance(np.zeros((1, 3)), np.array([True]), 120, 1 / 120, np.array([0.5]))
    assert abs(body.heading[0] - 0.5) < 1e-9
