"""The vectorised PID: gains, derivative on measurement, clipping, anti-windup, reset, masks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visswarm_fly.core.pid import VectorPID, as_mask, clip_norm

DT = 1.0 / 30.0


def test_clip_norm_scales_only_long_rows_and_keeps_direction() -> None:
    v = np.array([[3.0, 4.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    out = clip_norm(v, 1.0)
    np.testing.assert_allclose(out[0], [0.6, 0.8, 0.0])
    np.testing.assert_array_equal(out[1:], v[1:])


def test_clip_norm_accepts_one_limit_per_row() -> None:
    v = np.array([[2.0, 0.0], [0.0, 2.0]])
    np.testing.assert_allclose(clip_norm(v, np.array([1.0, 3.0])), [[1.0, 0.0], [0.0, 2.0]])


def test_as_mask_from_none_indices_and_mask() -> None:
    assert as_mask(None, 3).tolist() == [True, True, True]
    assert as_mask([0, 2], 3).tolist() == [True, False, True]
    assert as_mask(np.array([False, True, False]), 3).tolist() == [False, True, False]
    with pytest.raises(ValueError):
        as_mask(np.array([True, False]), 3)


def test_proportional_term_and_norm_clip() -> None:
    pid = VectorPID(2, 3, kp=0.5, ki=0.0, kd=0.0, max_norm=1.0)
    error = np.array([[1.0, 0.0, 0.0], [0.0, 30.0, 40.0]])
    out = pid.update(error, DT)
    np.testing.assert_allclose(out[0], [0.5, 0.0, 0.0])
    np.testing.assert_allclose(out[1], [0.0, 0.6, 0.8])  # clipped to norm 1, same direction


def test_derivative_uses_the_given_measurement_rate() -> None:
    pid = VectorPID(1, 3, kp=0.0, ki=0.0, kd=2.0, max_norm=100.0)
    out = pid.update(np.zeros((1, 3)), DT, measurement_rate=np.array([[1.0, -2.0, 0.5]]))
    np.testing.assert_allclose(out, [[-2.0, 4.0, -1.0]])


def test_derivative_on_measurement_by_difference_starts_without_a_spike() -> None:
    pid = VectorPID(1, 1, kp=0.0, ki=0.0, kd=1.0, max_norm=100.0)
    first = pid.update(np.zeros((1, 1)), DT, measurement=np.array([[5.0]]))
    assert first[0, 0] == 0.0  # no previous measurement yet: no derivative
    second = pid.update(np.zeros((1, 1)), DT, measurement=np.array([[5.1]]))
    assert second[0, 0] == pytest.approx(-0.1 / DT)


def test_setpoint_change_gives_no_derivative_kick() -> None:
    """The error jumps, the measurement does not: the output changes by kp * Δe only."""
    pid = VectorPID(1, 1, kp=0.2, ki=0.0, kd=0.9, max_norm=100.0)
    measured = np.array([[3.0]])
    before = pid.update(np.array([[1.0]]), DT, measurement=measured)
    after = pid.update(np.array([[11.0]]), DT, measurement=measured)
    assert after[0, 0] - before[0, 0] == pytest.approx(0.2 * 10.0)


def test_integral_accumulates_error_times_dt() -> None:
    pid = VectorPID(1, 1, kp=0.0, ki=0.5, kd=0.0, max_norm=100.0)
    for _ in range(30):
        out = pid.update(np.array([[2.0]]), DT)
    assert out[0, 0] == pytest.approx(0.5 * 2.0 * 30 * DT)
    np.testing.assert_allclose(pid.integral, [[2.0]])


def test_no_windup_while_saturated_and_unwinds_at_once() -> None:
    pid = VectorPID(1, 1, kp=1.0, ki=1.0, kd=0.0, max_norm=1.0)
    for _ in range(300):  # 10 s far from the setpoint, output pinned at the clip
        out = pid.update(np.array([[5.0]]), DT)
        assert out[0, 0] == pytest.approx(1.0)
    assert pid.integral[0, 0] < 1.0  # grew only while the output was below the clip
    # Once the error reverses, the output follows immediately (no stored windup to burn off).
    out = pid.update(np.array([[-0.5]]), DT)
    assert out[0, 0] < 0.5


def test_reset_clears_only_the_selected_agents() -> None:
    pid = VectorPID(3, 1, kp=0.0, ki=1.0, kd=1.0, max_norm=100.0)
    for k in range(3):
        pid.update(np.ones((3, 1)), DT, measurement=np.full((3, 1), float(k)))
    pid.reset([1])
    np.testing.assert_allclose(pid.integral[:, 0], [3 * DT, 0.0, 3 * DT])
    assert pid.has_previous.tolist() == [True, False, True]
    pid.reset()
    assert not pid.integral.any()
    assert not pid.has_previous.any()


def test_inactive_agents_output_zero_and_keep_their_state() -> None:
    pid = VectorPID(2, 1, kp=1.0, ki=1.0, kd=0.0, max_norm=100.0)
    out = pid.update(np.array([[1.0], [1.0]]), DT, active=np.array([True, False]))
    assert out[1, 0] == 0.0
    assert out[0, 0] > 0.0
    assert pid.integral[1, 0] == 0.0


@given(
    st.lists(
        st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-5, 5), st.booleans()),
        min_size=1,
        max_size=6,
    ),
    st.integers(1, 8),
)
def test_vectorised_equals_independent_single_agent_pids(
    agents: list[tuple[float, float, float, bool]], steps: int
) -> None:
    """N agents in one PID behave exactly like N separate one-agent PIDs."""
    gains = {"kp": 0.7, "ki": 0.05, "kd": 1.3, "max_norm": 5.0}
    n = len(agents)
    together = VectorPID(n, 1, **gains)
    alone = [VectorPID(1, 1, **gains) for _ in range(n)]
    error = np.array([[a[0]] for a in agents])
    rate = np.array([[a[2]] for a in agents])
    active = np.array([a[3] for a in agents])
    for k in range(steps):
        e = error + k * np.array([[a[1]] for a in agents]) * DT
        out = together.update(e, DT, measurement_rate=rate, active=active)
        for i, single in enumerate(alone):
            expected = single.update(e[i : i + 1], DT, measurement_rate=rate[i : i + 1])
            if not active[i]:
                expected = np.zeros((1, 1))
                single.reset()
            np.testing.assert_allclose(out[i], expected[0], atol=1e-12)
