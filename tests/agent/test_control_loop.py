"""The onboard control step (the core SwarmController with N = 1) and loop timing."""

from __future__ import annotations

import numpy as np
import pytest

from visswarm_fly.agent.loop_timing import LoopTiming
from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.mission.loader import parse_mission


def mission(**extra: object) -> object:
    data = {
        "name": "t",
        "swarm": {"agents": 3, "start": {"positions": [[0, 0, 10], [6, 0, 10], [0, 6, 10]]}},
        **extra,
    }
    return parse_mission(data, "test.yaml")


def test_swarm_off_gives_zero_and_on_starts_a_follower() -> None:
    step = SwarmStep(mission(), 1)  # type: ignore[arg-type]
    p, v = np.array([0.0, 0.0, 10.0]), np.zeros(3)
    assert np.all(step.step(p, v, 0.0, np.zeros((0, 3)), 1 / 30) == 0.0)
    step.start()
    assert step.target is None and step.direction is None  # the start rule
    step.set_target((0.0, 0.0, 10.0))  # target here
    # Alone, at its target and still: nothing to do.
    np.testing.assert_allclose(step.step(p, v, 0.0, np.zeros((0, 3)), 1 / 30), 0.0, atol=1e-12)


def test_close_neighbour_repels_far_one_attracts() -> None:
    step = SwarmStep(mission(), 1)  # type: ignore[arg-type]
    p = np.array([0.0, 0.0, 10.0])
    step.start()
    step.release()
    near = step.step(p, np.zeros(3), 0.3, np.array([[1.5, 0.0, 10.0]]), 1 / 30)
    assert near[0] < 0.0  # pushed away (-x) from a neighbour at +x, whatever the heading
    step.start()
    step.release()
    far = step.step(p, np.zeros(3), 0.3, np.array([[30.0, 0.0, 10.0]]), 1 / 30)
    assert far[0] > 0.0


def test_target_pulls_and_output_is_clamped_to_flight_max_accel() -> None:
    m = mission(flight={"max_accel": 0.3})
    step = SwarmStep(m, 2)  # type: ignore[arg-type]
    p = np.array([6.0, 0.0, 10.0])
    step.start()
    step.set_target((60.0, 0.0, 10.0))
    a = step.step(p, np.zeros(3), 0.0, np.zeros((0, 3)), 1 / 30)
    assert a[0] > 0.0 and np.linalg.norm(a) <= 0.3 + 1e-9


def test_heading_rate_from_mission() -> None:
    step = SwarmStep(mission(observation={"heading_rate": 0.25}), 1)  # type: ignore[arg-type]
    assert step.heading_rate == pytest.approx(0.25)


def test_loop_timing_statistics_and_missed_deadlines() -> None:
    timing = LoopTiming(period=0.1)
    starts = [0.0, 0.1, 0.2, 0.36, 0.4]
    for i, t in enumerate(starts):
        timing.record(t, scheduled=0.1 * i)
    assert timing.iterations == 5 and timing.missed == 1
    assert timing.mean == pytest.approx(0.1)
    assert timing.jitter is not None and timing.jitter > 0.0
    assert timing.missed_fraction == pytest.approx(0.2)
