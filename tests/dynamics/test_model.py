"""The one vehicle model: integrator, lag, limits, wind, ground; and sim and SITL fly it alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visswarm_fly.dynamics import GRAVITY, Limits, ModelConfig, Vehicles, WindConfig
from visswarm_fly.sim.physics import PointMasses
from visswarm_fly.sitl.physics import Airframe
from visswarm_fly.sitl.physics import Limits as StubLimits

DT = 0.01


def _one(
    config: ModelConfig | None = None, limits: Limits | None = None, z: float = 10.0
) -> Vehicles:
    return Vehicles(np.array([[0.0, 0.0, z]]), limits or Limits(), config or ModelConfig())


def _fly(body: Vehicles, command: tuple[float, float, float], seconds: float) -> None:
    c = np.array([command])
    for _ in range(round(seconds / DT)):
        body.advance(c, 1, DT)


def test_without_lag_it_is_semi_implicit_euler() -> None:
    body = _one()
    body.advance(np.array([[1.0, 0.0, 0.0]]), 4, 0.25)
    np.testing.assert_allclose(body.v[0], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(body.p[0], [0.625, 0.0, 10.0])  # a dt² (1+2+3+4)
    np.testing.assert_array_equal(body.a[0], [1.0, 0.0, 0.0])


def test_first_order_lag_matches_the_analytic_solution() -> None:
    tau, t_end = 0.2, 2.0
    body = _one(ModelConfig(lag=tau))
    _fly(body, (0.0, 1.0, 0.0), t_end)
    v_expected = t_end - tau * (1.0 - math.exp(-t_end / tau))
    y_expected = t_end**2 / 2 - tau * t_end + tau**2 * (1.0 - math.exp(-t_end / tau))
    assert body.v[0, 1] == pytest.approx(v_expected, abs=0.02)
    assert body.p[0, 1] == pytest.approx(y_expected, abs=0.03)
    assert body.a[0, 1] == pytest.approx(1.0 - math.exp(-t_end / tau), abs=1e-9)


def test_norm_and_axis_limits_both_apply() -> None:
    norm = _one(limits=Limits(speed=2.0, accel=1.0))
    norm.advance(np.array([[0.0, 30.0, 40.0]]), 1, 0.1)
    np.testing.assert_allclose(norm.a[0], [0.0, 0.6, 0.8])  # |a| = 1, direction kept
    _fly(norm, (0.0, 30.0, 40.0), 5.0)
    assert np.linalg.norm(norm.v[0]) == pytest.approx(2.0)
    axes = _one(
        limits=Limits(
            horizontal_speed=2.0,
            climb_speed=1.0,
            descent_speed=0.5,
            horizontal_accel=3.0,
            up_accel=2.0,
            down_accel=1.5,
        ),
        z=50.0,
    )
    _fly(axes, (100.0, 0.0, 100.0), 5.0)
    assert math.hypot(axes.v[0, 0], axes.v[0, 1]) == pytest.approx(2.0)
    assert axes.v[0, 2] == pytest.approx(1.0)
    np.testing.assert_allclose(axes.a[0], [3.0, 0.0, 2.0])
    _fly(axes, (0.0, 0.0, -100.0), 5.0)
    assert axes.v[0, 2] == pytest.approx(-0.5)
    assert axes.a[0, 2] == pytest.approx(-1.5)


def test_without_thrust_it_falls_and_the_ground_holds_it() -> None:
    body = _one(ModelConfig(ground_friction=True), z=8.0)
    body.v[0] = [1.0, 0.0, 0.0]
    off = np.array([False])
    assert not body.on_ground[0]
    for _ in range(300):
        body.advance(np.array([[5.0, 0.0, 5.0]]), 1, DT, thrust=off)
    assert body.p[0, 2] == 0.0 and body.on_ground[0]
    np.testing.assert_array_equal(body.v[0], [0.0, 0.0, 0.0])  # friction: no sliding
    assert body.impact_speed[0] == pytest.approx(math.sqrt(2 * GRAVITY * 8.0), rel=0.02)


def test_ground_friction_stops_sliding_unless_the_command_lifts() -> None:
    slide, stop = _one(z=0.0), _one(ModelConfig(ground_friction=True), z=0.0)
    for body in (slide, stop):
        _fly(body, (1.0, 0.0, -1.0), 1.0)  # pushed sideways and into the ground
    assert slide.p[0, 0] > 0.4 and slide.p[0, 2] == 0.0  # the model's point mass slides
    # friction: the velocity is dropped after every step (what remains is a creep of a dt²)
    assert stop.p[0, 0] < 0.05 * slide.p[0, 0] and stop.on_ground[0]
    np.testing.assert_array_equal(stop.v[0], 0.0)
    _fly(stop, (1.0, 0.0, 2.0), 1.0)  # a lifting command takes off (and moves sideways)
    assert stop.p[0, 2] > 0.5 and stop.p[0, 0] > 0.2 and not stop.on_ground[0]


def test_steady_wind_pushes_and_gusts_are_seeded() -> None:
    calm = _one(ModelConfig(wind=WindConfig(steady=(0.5, 0.0, 0.0))))
    _fly(calm, (0.0, 0.0, 0.0), 2.0)
    assert calm.v[0, 0] == pytest.approx(1.0)

    def gusts(seed: int) -> np.ndarray:
        body = _one(ModelConfig(wind=WindConfig(gust_std=0.3, gust_tau=0.5, seed=seed)))
        samples = []
        for _ in range(4000):
            body.advance(np.zeros((1, 3)), 1, DT)
            samples.append(body.gust[0].copy())
        return np.array(samples)

    one, again, other = gusts(1), gusts(1), gusts(2)
    np.testing.assert_array_equal(one, again)
    assert not np.array_equal(one, other)
    assert one.std(axis=0) == pytest.approx([0.3, 0.3, 0.3], rel=0.3)  # stationary spread


def test_inactive_vehicles_are_left_exactly_alone() -> None:
    body = Vehicles(
        np.array([[0.0, 0.0, 10.0], [5.0, 0.0, 10.0]]),
        Limits(),
        ModelConfig(lag=0.1, wind=WindConfig(steady=(1.0, 0.0, 0.0), gust_std=0.2)),
    )
    body.advance(np.ones((2, 3)), 10, DT, active=np.array([True, False]))
    np.testing.assert_array_equal(body.p[1], [5.0, 0.0, 10.0])
    np.testing.assert_array_equal(body.v[1], 0.0)
    np.testing.assert_array_equal(body.gust[1], 0.0)
    assert body.p[0, 0] > 0.0


def test_simulator_and_sitl_stub_fly_the_same_model() -> None:
    """An agent of the simulator with the stub's lag and wind, and the stub's airframe,
    under the same commands: the same trajectory, bit for bit (the stub's NED z negated)."""
    lag, wind_ned = 0.1, (0.3, -0.2, 0.05)
    stub = Airframe(lag_tau=lag, wind=WindConfig(steady=wind_ned))
    stub.position = [1.0, 2.0, -10.0]
    stub.on_ground = False
    wide = StubLimits(20.0, 8.0, 8.0, 15.0, 15.0, 15.0)  # nothing clips
    sim = PointMasses(
        np.array([[1.0, 2.0, 10.0]]),
        np.array([50.0]),
        np.array([50.0]),
        configs=ModelConfig(
            lag=lag,
            ground_friction=True,
            wind=WindConfig(steady=(wind_ned[0], wind_ned[1], -wind_ned[2])),
        ),
    )
    rng = np.random.default_rng(3)
    for _ in range(300):
        ned = rng.normal(0.0, 1.0, 3)
        stub.step(DT, (ned[0], ned[1], ned[2]), 0.0, wide, thrust=True)
        sim.advance(np.array([[ned[0], ned[1], -ned[2]]]), np.array([True]), 1, DT, np.zeros(1))
        p, v = stub.position, stub.velocity
        assert (sim.p[0, 0], sim.p[0, 1], -sim.p[0, 2]) == (p[0], p[1], p[2])
        assert (sim.v[0, 0], sim.v[0, 1], -sim.v[0, 2]) == (v[0], v[1], v[2])
