"""The glue (SwarmController): frames, view filter, visual kernel, augmented controller, clamp."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from visswarm_fly.core import render_observation, visual_acceleration
from visswarm_fly.core.augmented import AugmentedController
from visswarm_fly.core.frames import local_to_world_vector, world_to_local
from visswarm_fly.core.observation import neighbours_in_view
from visswarm_fly.core.params import ControllerConfig, ObservationConfig, PIDGains
from visswarm_fly.core.swarm_controller import SwarmController, visible_neighbours

DT = 1.0 / 30.0
VISION_ONLY = ControllerConfig(drag=0.0)
SEEING = ObservationConfig()


def all_others(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR of 'every other agent' for each agent: (T, 3) world positions and starts (N+1,)."""
    n = len(positions)
    rows = [positions[j] for i in range(n) for j in range(n) if j != i]
    return np.array(rows).reshape(-1, 3), np.arange(0, n * (n - 1) + 1, n - 1, dtype=np.int64)


def swarm_step(
    controller: SwarmController,
    positions: np.ndarray,
    velocities: np.ndarray | None = None,
    headings: np.ndarray | None = None,
) -> np.ndarray:
    n = len(positions)
    others, starts = all_others(positions)
    v = np.zeros((n, 3)) if velocities is None else velocities
    psi = np.zeros(n) if headings is None else headings
    return controller.step(positions, v, psi, others, starts, DT)


def pair(distance: float, direction: np.ndarray) -> np.ndarray:
    centre = np.array([0.0, 0.0, 10.0])
    return np.array([centre, centre + distance * direction / np.linalg.norm(direction)])


@pytest.mark.parametrize("direction", [[1, 0, 0], [0, 1, 0], [1, 1, 1], [-2, 1, -1]])
def test_a_close_pair_repels_and_a_far_pair_attracts(direction: list[float]) -> None:
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    controller = SwarmController(VISION_ONLY, SEEING, 2, 100.0, np.random.default_rng(0))
    close = swarm_step(controller, pair(3.0, u))
    assert np.dot(close[0], u) < 0 < np.dot(close[1], u)  # each pushed away from the other
    far = swarm_step(controller, pair(15.0, u))
    assert np.dot(far[0], u) > 0 > np.dot(far[1], u)  # each pulled toward the other
    for a in (close, far):  # along the line joining them, within discretisation
        assert np.linalg.norm(np.cross(a[0], u)) < 0.05 * np.linalg.norm(a[0])


def test_a_swarm_step_equals_the_hand_composed_pipeline() -> None:
    rng = np.random.default_rng(3)
    n = 5
    positions = rng.uniform(-8, 8, (n, 3)) + np.array([0.0, 0.0, 10.0])
    velocities = rng.uniform(-1, 1, (n, 3))
    headings = rng.uniform(-np.pi, np.pi, n)
    config = ControllerConfig(s_vis=1.5, drag=0.05, target=PIDGains(0.2, 0.01, 0.9, 0.5))
    observation = ObservationConfig(range=12.0, blind_spots="uvdar", resolution=(91, 180))
    glue = SwarmController(config, observation, n, 5.0, np.random.default_rng(0))
    glue.set_target([1, 3], [30.0, 0.0, 10.0])
    by_hand = AugmentedController(config, n, 5.0)
    by_hand.set_target([1, 3], [30.0, 0.0, 10.0])

    for _ in range(3):
        got = swarm_step(glue, positions, velocities, headings)
        a_vis = np.zeros((n, 3))
        for i in range(n):
            others = np.delete(positions, i, axis=0)
            local = world_to_local(others, positions[i], headings[i])
            seen = neighbours_in_view(local, observation, None)
            image = render_observation(seen, observation.radius, observation.resolution)
            a_local = visual_acceleration(image, config.s_rep, config.s_att, config.response)
            a_vis[i] = local_to_world_vector(a_local, headings[i])
        expected = by_hand.step(a_vis, positions, velocities, DT, np.random.default_rng(0))
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
        positions = positions + velocities * DT
    assert glue.seen_counts.tolist() == [
        len(
            neighbours_in_view(
                world_to_local(np.delete(positions - velocities * DT, i, 0), p, h),
                observation,
                None,
            )
        )
        for i, (p, h) in enumerate(zip(positions - velocities * DT, headings, strict=True))
    ]


def relative_errors(a: np.ndarray, reference: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a - reference, axis=1) / np.linalg.norm(reference, axis=1)


def test_same_world_geometry_under_any_heading_gives_the_same_world_acceleration() -> None:
    """The picture turns with the heading, the world acceleration does not.

    Headings on the pixel grid (multiples of Δα = 1°) shift the image by whole columns:
    equal to rounding. Headings between grid columns move silhouettes by a sub-pixel
    amount, which changes their edge counts: equal within discretisation (a missing
    rotation back into W would be off by ~100% at these angles).
    """
    rng = np.random.default_rng(5)
    positions = np.vstack(
        [[0.0, 0.0, 10.0], rng.uniform(-6, 6, (6, 3)) + np.array([0.0, 0.0, 10.0])]
    )

    def accelerations(heading: float) -> np.ndarray:
        controller = SwarmController(VISION_ONLY, SEEING, 7, 100.0, np.random.default_rng(0))
        return swarm_step(controller, positions, headings=np.full(7, heading))

    reference = accelerations(0.0)
    for degrees in (37, 90, 180, -123):
        assert relative_errors(accelerations(np.radians(degrees)), reference).max() < 1e-9
    for heading in (1.0, 2.5, -2.0, 0.3):
        assert relative_errors(accelerations(heading), reference).max() < 0.15


def test_a_lone_agent_flies_on_the_augmented_parts_alone() -> None:
    config = ControllerConfig(drag=0.5, target=PIDGains(1.0, 0.0, 0.0, 100.0))
    controller = SwarmController(config, SEEING, 1, 100.0, np.random.default_rng(0))
    controller.set_target(None, [1.0, 2.0, 3.0])
    out = controller.step(np.zeros((1, 3)), [[1.0, 0.0, 0.0]], [0.3], np.zeros((0, 3)), [0, 0], DT)
    np.testing.assert_allclose(out, [[0.5, 2.0, 3.0]])
    assert controller.seen_counts.tolist() == [0]


def test_output_is_clamped_to_max_accel() -> None:
    controller = SwarmController(VISION_ONLY, SEEING, 2, 2.0, np.random.default_rng(0))
    a = swarm_step(controller, pair(1.2, np.array([1.0, 0.0, 0.0])))
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 2.0)


def test_non_finite_neighbours_are_dropped_before_the_controller() -> None:
    controller = SwarmController(VISION_ONLY, SEEING, 1, 100.0, np.random.default_rng(0))
    me = np.array([[0.0, 0.0, 10.0]])
    clean = controller.step(me, np.zeros((1, 3)), [0.0], [[4.0, 0.0, 10.0]], [0, 1], DT)
    dirty_rows = [[4.0, 0.0, 10.0], [np.nan, 0.0, 0.0], [np.inf, 1.0, 1.0]]
    dirty = controller.step(me, np.zeros((1, 3)), [0.0], dirty_rows, [0, 3], DT)
    np.testing.assert_array_equal(dirty, clean)
    assert np.all(np.isfinite(dirty))
    assert controller.seen_counts.tolist() == [1]


def test_range_limit_hides_far_neighbours() -> None:
    near_only = dataclasses.replace(SEEING, range=10.0)
    controller = SwarmController(VISION_ONLY, near_only, 1, 100.0, np.random.default_rng(0))
    far = controller.step(np.zeros((1, 3)), np.zeros((1, 3)), [0.0], [[15.0, 0, 0]], [0, 1], DT)
    np.testing.assert_array_equal(far, 0.0)
    assert controller.seen_counts.tolist() == [0]


def test_noise_comes_from_the_callers_generator() -> None:
    noisy = dataclasses.replace(SEEING, noise_std=0.3)
    runs = []
    for seed in (1, 1, 2):
        controller = SwarmController(VISION_ONLY, noisy, 2, 100.0, np.random.default_rng(seed))
        runs.append(swarm_step(controller, pair(4.0, np.array([1.0, 0.5, 0.0]))))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])


def test_visible_neighbours_keeps_csr_blocks_aligned() -> None:
    offsets = np.array([[1.0, 0, 0], [20.0, 0, 0], [0, 0, 5.0], [2.0, 0, 0], [0, 3.0, 0]])
    starts = np.array([0, 2, 2, 5], dtype=np.int64)
    config = ObservationConfig(range=10.0, blind_spots="vertical")
    kept, new_starts = visible_neighbours(offsets, starts, config, None)
    assert new_starts.tolist() == [0, 1, 1, 3]
    np.testing.assert_array_equal(kept, [[1.0, 0, 0], [2.0, 0, 0], [0, 3.0, 0]])


def test_inactive_agents_get_zero_and_restart_with_fresh_pids() -> None:
    config = ControllerConfig(drag=0.0, s_vis=0.0, target=PIDGains(0.0, 1.0, 0.0, 100.0))
    controller = SwarmController(config, SEEING, 2, 100.0, np.random.default_rng(0))
    controller.set_target(None, [1.0, 0.0, 0.0])
    controller.set_active([1], False)
    positions = np.array([[0.0, 0.0, 0.0], [0.0, 50.0, 0.0]])
    for _ in range(30):
        out = swarm_step(controller, positions)
    np.testing.assert_array_equal(out[1], 0.0)
    assert out[0, 0] == pytest.approx(1.0)  # agent 0 integrated 1 s of error
    controller.set_active(None, True)
    out = swarm_step(controller, positions)
    assert out[1, 0] == pytest.approx(DT)  # fresh integral after switching on
    assert out[0, 0] == pytest.approx(1.0 + DT)  # already on: untouched


def test_heading_rates_come_from_the_observation_config() -> None:
    spinning = dataclasses.replace(SEEING, heading_rate=0.4)
    controller = SwarmController(VISION_ONLY, spinning, 3, 5.0, np.random.default_rng(0))
    np.testing.assert_array_equal(controller.heading_rates, [0.4, 0.4, 0.4])


def test_a_non_finite_own_state_commands_zero_and_recovers() -> None:
    config = ControllerConfig(drag=0.0, s_vis=0.0, target=PIDGains(1.0, 1.0, 0.0, 100.0))
    controller = SwarmController(config, SEEING, 2, 5.0, np.random.default_rng(0))
    controller.set_target(None, [1.0, 0.0, 0.0])
    positions = np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    out = swarm_step(controller, positions)
    np.testing.assert_array_equal(out[1], 0.0)
    assert out[0, 0] > 0.0
    assert controller.non_finite_steps.tolist() == [0, 1]
    assert np.all(np.isfinite(controller.augmented.target_pid.integral))
    out = swarm_step(controller, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(out[1], [1.0 + DT, 0.0, 0.0])  # fresh PID, finite again
    np.testing.assert_allclose(out[0], [1.0 + 2 * DT, 0.0, 0.0])
