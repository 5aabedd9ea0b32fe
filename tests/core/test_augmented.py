"""The augmented controller (docs/model.md, section 4): every part alone, then the weighted sum."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visswarm_fly.core.augmented import (
    AugmentedController,
    altitude_band_error,
    limit_turning,
    random_unit_vectors,
    wall_push,
)
from visswarm_fly.core.params import (
    AltitudeBandConfig,
    ControllerConfig,
    PIDGains,
    SpeedConfig,
    WallsConfig,
)

DT = 1.0 / 30.0
ZERO = np.zeros((1, 3))
vectors = st.lists(st.floats(-10, 10), min_size=3, max_size=3).map(np.array)

# Only the part under test is on: no vision weight, no drag, no target unless set.
BARE = ControllerConfig(s_vis=0.0, drag=0.0)


def step(
    controller: AugmentedController,
    p: list[float],
    v: list[float],
    a_vis: list[float] | None = None,
    seed: int = 0,
) -> np.ndarray:
    a = np.zeros((1, 3)) if a_vis is None else np.array([a_vis], dtype=float)
    out = controller.step(
        a, np.array([p], float), np.array([v], float), DT, np.random.default_rng(seed)
    )
    return out[0]


# --------------------------------------------------------------------------- turning limiter


@given(vectors, vectors)
def test_limiter_with_k_one_is_the_identity(a: np.ndarray, v: np.ndarray) -> None:
    out = limit_turning(a, v, 1.0)
    np.testing.assert_allclose(out, a, atol=1e-9)


@given(vectors, vectors)
def test_limiter_with_k_zero_keeps_only_the_part_along_v(a: np.ndarray, v: np.ndarray) -> None:
    out = limit_turning(a, v, 0.0)
    if np.linalg.norm(v) > 0.1:
        assert np.linalg.norm(np.cross(out, v)) <= 1e-9 * (
            1 + np.linalg.norm(a) * np.linalg.norm(v)
        )
        assert np.dot(out, v) == pytest.approx(np.dot(a, v), abs=1e-9)
    else:
        np.testing.assert_array_equal(out, a)


def test_limiter_blends_linearly_and_is_off_at_low_speed() -> None:
    a = np.array([[1.0, 2.0, 0.0], [1.0, 2.0, 0.0]])
    v = np.array([[3.0, 0.0, 0.0], [0.1, 0.0, 0.0]])  # second: exactly 0.1 m/s, inactive
    np.testing.assert_allclose(limit_turning(a[0], v[0], 0.25), [1.0, 0.5, 0.0])
    np.testing.assert_array_equal(limit_turning(a[1], v[1], 0.25), a[1])


def test_controller_applies_limiter_to_a_vis_only_when_configured() -> None:
    on = AugmentedController(dataclasses.replace(BARE, s_vis=2.0, turning=0.0), 1, 100.0)
    off = AugmentedController(dataclasses.replace(BARE, s_vis=2.0), 1, 100.0)
    np.testing.assert_allclose(step(on, [0, 0, 0], [1, 0, 0], [1, 1, 1]), [2.0, 0.0, 0.0])
    np.testing.assert_allclose(step(off, [0, 0, 0], [1, 0, 0], [1, 1, 1]), [2.0, 2.0, 2.0])


# --------------------------------------------------------------------------- drag


def test_drag_is_minus_d_v() -> None:
    controller = AugmentedController(dataclasses.replace(BARE, drag=0.55), 1, 100.0)
    np.testing.assert_allclose(step(controller, [5, 5, 5], [1, -2, 3]), [-0.55, 1.1, -1.65])


# --------------------------------------------------------------------------- target PID


def target_controller(
    kp: float = 0.2, ki: float = 0.0, kd: float = 0.9, m: float = 0.5
) -> AugmentedController:
    config = dataclasses.replace(BARE, target=PIDGains(kp=kp, ki=ki, kd=kd, max=m))
    return AugmentedController(config, 1, 100.0)


def test_followers_get_no_target_acceleration() -> None:
    controller = target_controller()
    np.testing.assert_array_equal(step(controller, [1, 2, 3], [0.5, 0, 0]), [0, 0, 0])


def test_target_pid_proportional_and_derivative_on_velocity() -> None:
    controller = target_controller(kp=0.2, kd=0.9, m=100.0)
    controller.set_target(None, [10.0, 0.0, 0.0])
    # e = (10, 0, 0), v = (0, 1, 0): kp e - kd v
    np.testing.assert_allclose(step(controller, [0, 0, 0], [0, 1, 0]), [2.0, -0.9, 0.0])


def test_target_pid_output_clipped_to_m() -> None:
    controller = target_controller(m=0.5)
    controller.set_target(None, [60.0, 0.0, 80.0])
    out = step(controller, [0, 0, 0], [0, 0, 0])
    assert np.linalg.norm(out) == pytest.approx(0.5)
    np.testing.assert_allclose(out / np.linalg.norm(out), [0.6, 0.0, 0.8])


def test_new_target_gives_no_derivative_kick() -> None:
    """Moving the target changes the output by kp * Δe exactly: no spike from the jump."""
    controller = target_controller(kp=0.2, kd=0.9, m=100.0)
    controller.set_target(None, [1.0, 0.0, 0.0])
    before = step(controller, [0, 0, 0], [0.3, 0, 0])
    controller.set_target(None, [11.0, 0.0, 0.0])
    after = step(controller, [0, 0, 0], [0.3, 0, 0])
    np.testing.assert_allclose(after - before, [0.2 * 10.0, 0.0, 0.0])


def test_new_target_resets_the_integral_and_release_drops_it() -> None:
    controller = target_controller(kp=0.0, ki=1.0, kd=0.0, m=100.0)
    controller.set_target(None, [1.0, 0.0, 0.0])
    for _ in range(30):
        out = step(controller, [0, 0, 0], [0, 0, 0])
    assert out[0] == pytest.approx(1.0)  # ∫ e dt over 1 s
    controller.set_target(None, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(step(controller, [0, 0, 0], [0, 0, 0]), [0.0, DT, 0.0])
    controller.release(None)
    np.testing.assert_array_equal(step(controller, [0, 0, 0], [0, 0, 0]), [0, 0, 0])
    assert not controller.target_pid.integral.any()


def test_targets_are_per_agent() -> None:
    controller = AugmentedController(
        dataclasses.replace(BARE, target=PIDGains(1.0, 0.0, 0.0, 100.0)), 3, 100.0
    )
    controller.set_target([0, 2], [[1.0, 0, 0], [0, 0, 2.0]])
    out = controller.step(
        np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), DT, np.random.default_rng(0)
    )
    np.testing.assert_allclose(out, [[1, 0, 0], [0, 0, 0], [0, 0, 2]])


# --------------------------------------------------------------------------- direction goal


def test_direction_goal_is_a_constant_push_of_norm_target_max() -> None:
    controller = target_controller(m=0.5)
    controller.set_direction(None, [3.0, 4.0, 0.0])
    for p, v in [([0, 0, 0], [0, 0, 0]), ([100, -5, 3], [2, 1, 0])]:
        np.testing.assert_allclose(step(controller, p, v), [0.3, 0.4, 0.0])
    controller.set_target(None, [0.0, 0.0, 0.0])  # a position target replaces the direction
    np.testing.assert_allclose(step(controller, [0, 0, 0], [0, 0, 0]), [0, 0, 0])
    with pytest.raises(ValueError):
        controller.set_direction(None, [0.0, 0.0, 0.0])


# --------------------------------------------------------------------------- self-propulsion


def speed_controller(target: float = 2.0) -> AugmentedController:
    speed = SpeedConfig(target=target, kp=0.9, ki=0.0, kd=0.0, max=0.5)
    return AugmentedController(dataclasses.replace(BARE, speed=speed), 1, 100.0)


def test_speed_pid_pushes_along_v_toward_the_target_speed() -> None:
    slow = step(speed_controller(2.0), [0, 0, 0], [0, 0.5, 0])  # 0.9 * 1.5 clipped to 0.5
    np.testing.assert_allclose(slow, [0.0, 0.5, 0.0])
    fast = step(speed_controller(2.0), [0, 0, 0], [0, 0, 2.2])  # 0.9 * -0.2, braking
    np.testing.assert_allclose(fast, [0.0, 0.0, -0.18])


def test_speed_pid_at_rest_pushes_along_a_random_direction_from_the_rng() -> None:
    a = step(speed_controller(), [0, 0, 0], [0, 0, 0], seed=7)
    b = step(speed_controller(), [0, 0, 0], [0, 0, 0], seed=7)
    c = step(speed_controller(), [0, 0, 0], [0, 0, 0], seed=8)
    assert np.linalg.norm(a) == pytest.approx(0.5)
    np.testing.assert_array_equal(a, b)  # reproducible from the caller's generator
    assert not np.allclose(a, c)


def test_random_propulsion_directions_are_unit_and_spread() -> None:
    d = random_unit_vectors(2000, np.random.default_rng(1))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.linalg.norm(d.mean(axis=0)) < 0.1  # no preferred direction


def test_speed_off_by_default_and_switchable_per_agent() -> None:
    controller = AugmentedController(BARE, 2, 100.0)
    v = np.array([[1.0, 0, 0], [1.0, 0, 0]])
    zero = controller.step(np.zeros((2, 3)), np.zeros((2, 3)), v, DT, np.random.default_rng(0))
    np.testing.assert_array_equal(zero, 0.0)
    controller.set_speed([1], True, target=1.5)
    out = controller.step(np.zeros((2, 3)), np.zeros((2, 3)), v, DT, np.random.default_rng(0))
    np.testing.assert_array_equal(out[0], 0.0)
    np.testing.assert_allclose(out[1], [0.9 * 0.5 + 0.1 * 0.5 * DT, 0.0, 0.0])  # default gains


# --------------------------------------------------------------------------- walls


WALLS = WallsConfig(min=(-50.0, -50.0, 0.0), max=(50.0, 50.0, 40.0), reach=15.0, gain=3.0)


def wall_repulsion(positions: np.ndarray, walls: WallsConfig) -> np.ndarray:
    lo, hi = np.array(walls.min), np.array(walls.max)
    return np.array([wall_push(p, lo, hi, walls.reach, walls.gain) for p in positions])


def test_walls_zero_beyond_reach_linear_inside_it_gain_at_and_past_the_wall() -> None:
    x = np.array([0.0, 35.0, 40.0, 45.0, 50.0, 60.0])
    p = np.stack([x, np.zeros_like(x), np.full_like(x, 20.0)], axis=1)
    push = wall_repulsion(p, WALLS)
    np.testing.assert_allclose(push[:, 0], [0.0, 0.0, -1.0, -2.0, -3.0, -3.0])
    np.testing.assert_array_equal(push[:, 1:], 0.0)


def test_walls_push_inward_from_every_face() -> None:
    near = np.array(
        [[-45, 0, 20], [45, 0, 20], [0, -45, 20], [0, 45, 20], [0, 0, 5], [0, 0, 35]], float
    )
    push = wall_repulsion(near, WALLS)
    expected = 2.0 * np.array(
        [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float
    )
    np.testing.assert_allclose(push, expected)


def test_walls_in_the_controller_with_strength() -> None:
    controller = AugmentedController(
        dataclasses.replace(BARE, walls=dataclasses.replace(WALLS, strength=0.5)), 1, 100.0
    )
    np.testing.assert_allclose(step(controller, [-40, 45, 20], [0, 0, 0]), [0.5, -1.0, 0.0])


# --------------------------------------------------------------------------- altitude band


BAND = AltitudeBandConfig(min=5.0, max=30.0, kp=0.7, ki=0.05, kd=1.3, max_accel=5.0)


def test_band_error_is_the_signed_distance_back_into_the_band() -> None:
    z = np.array([2.0, 5.0, 17.0, 30.0, 33.0])
    errors = [altitude_band_error(h, BAND.min, BAND.max) for h in z]
    np.testing.assert_allclose(errors, [3.0, 0.0, 0.0, 0.0, -3.0])


def test_altitude_band_is_zero_inside_even_while_climbing() -> None:
    controller = AugmentedController(dataclasses.replace(BARE, altitude_band=BAND), 1, 100.0)
    for z in np.linspace(6.0, 29.0, 20):
        np.testing.assert_array_equal(step(controller, [0, 0, z], [1, 0, 2.0]), 0.0)


def test_altitude_band_pushes_back_outside_on_z_only() -> None:
    controller = AugmentedController(dataclasses.replace(BARE, altitude_band=BAND), 2, 100.0)
    p = np.array([[3.0, 4.0, 2.0], [0.0, 0.0, 34.0]])
    v = np.array([[1.0, 1.0, -0.5], [0.0, 0.0, 0.0]])
    out = controller.step(np.zeros((2, 3)), p, v, DT, np.random.default_rng(0))
    np.testing.assert_allclose(out[:, :2], 0.0)
    assert out[0, 2] == pytest.approx(0.7 * 3.0 + 0.05 * 3.0 * DT + 1.3 * 0.5)
    assert out[1, 2] == pytest.approx(0.7 * -4.0 + 0.05 * -4.0 * DT)
    far = controller.step(
        np.zeros((2, 3)), p - [0, 0, 100.0], np.zeros((2, 3)), DT, np.random.default_rng(0)
    )
    assert far[0, 2] == pytest.approx(5.0)  # clipped to max_accel


def test_altitude_band_forgets_its_integral_inside_the_band() -> None:
    controller = AugmentedController(dataclasses.replace(BARE, altitude_band=BAND), 1, 100.0)
    for _ in range(60):
        step(controller, [0, 0, 4.0], [0, 0, 0])
    assert controller.altitude_pid.integral[0, 0] > 0.0
    step(controller, [0, 0, 10.0], [0, 0, 0])
    assert controller.altitude_pid.integral[0, 0] == 0.0


# --------------------------------------------------------------------------- sum and clamp


def test_weighted_sum_of_every_part_with_strengths() -> None:
    config = ControllerConfig(
        s_vis=1.5,
        drag=0.1,
        target=PIDGains(kp=1.0, ki=0.0, kd=0.0, max=100.0, strength=2.0),
        walls=dataclasses.replace(WALLS, strength=3.0),
        altitude_band=dataclasses.replace(BAND, ki=0.0, kd=0.0, strength=0.5),
    )
    controller = AugmentedController(config, 1, 100.0)
    controller.set_target(None, [1.0, 0.0, 0.0])
    out = step(controller, [0, -40, 2.0], [1, 0, 0], a_vis=[0, 0, 1])
    # vis 1.5 (0,0,1); drag -0.1 v; target 2 (1,40,-2); walls 3 (0, 1, 3 (1 - 2/15));
    # band 0.5 * 0.7 * 3 on z
    vis, drag, target = [0, 0, 1.5], [-0.1, 0, 0], [2.0, 80.0, -4.0]
    walls, band = [0, 3.0, 9.0 * (1 - 2 / 15)], [0, 0, 1.05]
    expected = np.sum([vis, drag, target, walls, band], axis=0)
    np.testing.assert_allclose(out, expected)


def test_final_clamp_to_max_accel_keeps_direction() -> None:
    controller = AugmentedController(dataclasses.replace(BARE, s_vis=1.0), 1, 5.0)
    out = step(controller, [0, 0, 0], [0, 0, 0], a_vis=[30.0, 0.0, 40.0])
    np.testing.assert_allclose(out, [3.0, 0.0, 4.0])


def test_reset_clears_every_pid_state() -> None:
    config = dataclasses.replace(
        BARE,
        target=PIDGains(0.0, 1.0, 0.0, 100.0),
        speed=SpeedConfig(kp=0.0, ki=1.0, kd=0.0),
        altitude_band=BAND,
    )
    controller = AugmentedController(config, 1, 100.0)
    controller.set_target(None, [5.0, 0.0, 0.0])
    for _ in range(5):
        step(controller, [0, 0, 1.0], [0.5, 0, 0])
    assert controller.target_pid.integral.any() and controller.speed_pid.integral.any()
    assert controller.altitude_pid.integral.any()
    controller.reset(None)
    for pid in (controller.target_pid, controller.speed_pid, controller.altitude_pid):
        assert not pid.integral.any()
        assert not pid.has_previous.any()


def test_n_agents_at_once_equal_n_single_agent_controllers() -> None:
    """The simulator's batch and the onboard N = 1 controller are the same controller."""
    config = ControllerConfig(
        turning=0.5,
        target=PIDGains(kp=0.2, ki=0.05, kd=0.9, max=0.5),
        speed=SpeedConfig(),
        walls=WALLS,
        altitude_band=BAND,
    )
    rng = np.random.default_rng(4)
    n = 6
    batch = AugmentedController(config, n, 5.0)
    singles = [AugmentedController(config, 1, 5.0) for _ in range(n)]
    batch.set_target([0, 1], [20.0, 0.0, 10.0])
    batch.set_direction([2], [0.0, 1.0, 0.0])
    batch.set_speed([3], False)
    for i in (0, 1):
        singles[i].set_target(None, [20.0, 0.0, 10.0])
    singles[2].set_direction(None, [0.0, 1.0, 0.0])
    singles[3].set_speed(None, False)
    for _ in range(5):
        a_vis = rng.normal(size=(n, 3))
        p = rng.uniform(-60, 60, (n, 3))
        v = rng.normal(size=(n, 3))
        got = batch.step(a_vis, p, v, DT, np.random.default_rng(0))
        for i, single in enumerate(singles):
            alone = single.step(a_vis[i : i + 1], p[i : i + 1], v[i : i + 1], DT, rng)
            np.testing.assert_allclose(got[i], alone[0], rtol=1e-12, atol=1e-15)
