"""The compiled vision step of SwarmController agrees with the public frames and view filter.

`swarm_controller.see_and_react` does t_W→L, noise, the view filter, render + react and the
rotation back into W in one compiled loop; these tests pin it to `frames.world_to_local`,
`observation.neighbours_in_view`, `visual_accelerations_batch` and
`frames.local_to_world_vector`, so the formulas cannot drift apart.
"""

from __future__ import annotations

import numpy as np
import pytest

from visswarm_fly.core.frames import local_to_world_vector, world_to_local
from visswarm_fly.core.observation import neighbours_in_view
from visswarm_fly.core.params import ControllerConfig, ObservationConfig
from visswarm_fly.core.swarm_controller import (
    SwarmController,
    see_and_react,
    see_and_react_parallel,
)
from visswarm_fly.core.visual import visual_accelerations_batch

CONTROL = ControllerConfig()


def scene(n: int, k: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """n agents, k world neighbours each (some non-finite): positions, headings, rows, starts."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-10, 10, (n, 3)) + np.array([0.0, 0.0, 10.0])
    headings = rng.uniform(-4, 4, n)
    rows = rng.uniform(-14, 14, (n * k, 3)) + np.array([0.0, 0.0, 10.0])
    rows[::7] = [np.nan, 0.0, 1.0]
    rows[3::11] = [np.inf, -np.inf, 0.0]
    return positions, headings, rows, np.arange(n + 1, dtype=np.int64) * k


def run(
    kernel: object, controller: SwarmController, positions: np.ndarray, headings: np.ndarray,
    rows: np.ndarray, starts: np.ndarray,
) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray]:
    n = len(positions)
    seen, counts, out = np.empty_like(rows), np.empty(n, dtype=np.int64), np.empty((n, 3))
    images, lits = controller._scratch
    ok = kernel(  # type: ignore[operator]
        0, n, rows, starts, positions, headings, np.zeros((0, 3)), seen, counts, out,
        *controller._vision_args, images, lits,
    )
    return bool(ok), seen, counts, out


@pytest.mark.parametrize(
    "observation",
    [
        ObservationConfig(),
        ObservationConfig(range=12.0, blind_spots="uvdar", resolution=(91, 180)),
        ObservationConfig(range=9.0, blind_spots="vertical"),
    ],
)
def test_the_compiled_step_uses_the_public_frames_and_view_filter(
    observation: ObservationConfig,
) -> None:
    n, k = 4, 9
    positions, headings, rows, starts = scene(n, k, seed=1)
    controller = SwarmController(CONTROL, observation, n, 5.0, np.random.default_rng(0))
    ok, seen, counts, out = run(see_and_react, controller, positions, headings, rows, starts)
    assert ok
    for i in range(n):
        block = rows[starts[i] : starts[i + 1]]
        with np.errstate(invalid="ignore"):
            local = world_to_local(block, positions[i], headings[i])
        expected = neighbours_in_view(local, observation, None)
        mine = seen[starts[i] : starts[i] + counts[i]]
        assert counts[i] == len(expected)
        np.testing.assert_allclose(mine, expected, rtol=1e-12, atol=1e-12)
        # The acceleration of exactly those offsets, rotated by the public L -> W rotation.
        a_local = visual_accelerations_batch(
            np.ascontiguousarray(mine), np.array([0, counts[i]], dtype=np.int64),
            observation.radius, observation.resolution, CONTROL.s_rep, CONTROL.s_att,
            CONTROL.response,
        )[0]
        np.testing.assert_allclose(
            out[i], local_to_world_vector(a_local, headings[i]), rtol=1e-12, atol=1e-15
        )
    assert np.any(counts < k)  # the non-finite rows (and range, blind spots) were dropped


def test_the_parallel_step_equals_the_serial_one() -> None:
    n, k = 40, 12
    positions, headings, rows, starts = scene(n, k, seed=2)
    serial = SwarmController(CONTROL, ObservationConfig(), 1, 5.0, np.random.default_rng(0))
    parallel = SwarmController(CONTROL, ObservationConfig(), n, 5.0, np.random.default_rng(0))
    a = run(see_and_react, serial, positions, headings, rows, starts)
    b = run(see_and_react_parallel, parallel, positions, headings, rows, starts)
    assert a[0] and b[0]
    np.testing.assert_array_equal(a[2], b[2])
    np.testing.assert_array_equal(a[3], b[3])


@pytest.mark.parametrize("starts", [[0, 2], [1, 3], [0, 3, 2], [0, 2, 5]])
def test_bad_csr_starts_are_refused(starts: list[int]) -> None:
    controller = SwarmController(CONTROL, ObservationConfig(), 2, 5.0, np.random.default_rng(0))
    rows = np.ones((3, 3))
    with pytest.raises(ValueError, match="starts"):
        controller.step(np.zeros((2, 3)), np.zeros((2, 3)), [0.0, 0.0], rows, starts, 0.1)
