"""Safety decisions and the clamp of every command, with exact times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visswarm_fly.decisions.safety import (
    OK,
    Reaction,
    Verdict,
    clamp_acceleration,
    clamp_norm,
    clamp_velocity,
    clamp_yaw_rate,
    geofence_verdict,
    ground_link_verdict,
    own_position_verdict,
    takeoff_blocker,
    worst,
)
from visswarm_fly.mission.schema import BoxFence, CylinderFence, FlightConfig

FLIGHT = FlightConfig(ground_hold_after=5.0, ground_land_after=20.0, pose_timeout=0.5)


@pytest.mark.parametrize(
    ("silent", "reaction"),
    [(0.0, Reaction.OK), (5.0, Reaction.OK), (5.01, Reaction.HOLD), (20.0, Reaction.HOLD),
     (20.01, Reaction.LAND), (500.0, Reaction.LAND)],
)
def test_ground_link(silent: float, reaction: Reaction) -> None:
    verdict = ground_link_verdict(100.0 + silent, 100.0, FLIGHT)
    assert verdict.reaction is reaction
    if reaction is not Reaction.OK:
        assert "ground station silent" in verdict.reason


def test_own_position() -> None:
    p = (1.0, 2.0, 3.0)
    assert own_position_verdict(10.0, 9.6, p, FLIGHT) == OK
    stale = own_position_verdict(10.0, 9.4, p, FLIGHT)
    assert stale.reaction is Reaction.HOLD and "stale" in stale.reason
    assert own_position_verdict(10.0, None, None, FLIGHT).reaction is Reaction.HOLD
    nan = own_position_verdict(10.0, 10.0, (math.nan, 0.0, 0.0), FLIGHT)
    assert nan.reaction is Reaction.HOLD and "invalid" in nan.reason


def test_geofence_box_and_cylinder() -> None:
    box = BoxFence(min=(-10.0, -10.0, 0.0), max=(10.0, 10.0, 20.0))
    assert geofence_verdict((0.0, 0.0, 5.0), box) == OK
    out = geofence_verdict((11.0, 0.0, 5.0), box)
    assert out.reaction is Reaction.HOLD and "outside geofence" in out.reason
    cyl = CylinderFence(center=(0.0, 0.0), radius=10.0, ceiling=15.0)
    assert geofence_verdict((6.0, 6.0, 5.0), cyl) == OK
    assert geofence_verdict((8.0, 8.0, 5.0), cyl).reaction is Reaction.HOLD
    assert geofence_verdict((0.0, 0.0, 15.5), cyl).reaction is Reaction.HOLD
    assert geofence_verdict((1e6, 0.0, 0.0), None) == OK


def test_worst_picks_most_severe() -> None:
    hold = Verdict(Reaction.HOLD, "a")
    land = Verdict(Reaction.LAND, "b")
    assert worst() == OK
    assert worst(OK, hold, land, Verdict(Reaction.HOLD, "c")) == land
    assert worst(OK, hold, Verdict(Reaction.HOLD, "c")) == hold


vectors = st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3)


@given(vectors, vectors, st.floats(0.1, 10.0), st.floats(0.1, 10.0))
def test_clamped_acceleration_within_limits(
    a: list[float], v: list[float], ma: float, ms: float
) -> None:
    out = clamp_acceleration(a, v, ma, ms)
    assert np.linalg.norm(out) <= ma * (1 + 1e-9)
    speed = np.linalg.norm(v)
    if speed >= ms and speed > 0:
        assert out @ (np.asarray(v) / speed) <= 1e-9  # never speeds up past the limit


def test_clamp_keeps_braking_and_small_commands() -> None:
    v = np.array([5.0, 0.0, 0.0])
    np.testing.assert_allclose(clamp_acceleration([-1.0, 0.5, 0.0], v, 3.0, 3.0), [-1.0, 0.5, 0.0])
    np.testing.assert_allclose(clamp_acceleration([2.0, 1.0, 0.0], v, 3.0, 3.0), [0.0, 1.0, 0.0])
    slow = clamp_acceleration([1.0, 1.0, 0.0], [1.0, 0, 0], 3.0, 3.0)
    np.testing.assert_allclose(slow, [1, 1, 0])
    big = clamp_acceleration([30.0, 40.0, 0.0], [0, 0, 0], 5.0, 3.0)
    np.testing.assert_allclose(big, [3, 4, 0])


def test_non_finite_commands_become_zero() -> None:
    assert np.all(clamp_norm([math.nan, 1.0, 1.0], 3.0) == 0.0)
    assert np.all(clamp_acceleration([math.inf, 0.0, 0.0], [0, 0, 0], 3.0, 3.0) == 0.0)
    assert np.all(clamp_velocity([0.0, -math.inf, 0.0], 3.0) == 0.0)
    assert clamp_yaw_rate(math.nan, 1.0) == 0.0


def test_velocity_and_yaw_rate_clamps() -> None:
    np.testing.assert_allclose(clamp_velocity([0.0, 6.0, 8.0], 5.0), [0.0, 3.0, 4.0])
    assert clamp_yaw_rate(2.0, 1.0) == 1.0 and clamp_yaw_rate(-2.0, 1.0) == -1.0
    assert clamp_yaw_rate(0.3, 1.0) == 0.3


@pytest.mark.parametrize(
    ("peers", "reason"),
    [([], ""),
     ([(2, (3.0, 0.0, 9.0))], ""),  # exactly the clearance aside: clear
     ([(2, (0.0, 2.99, 30.0))], "agent 2 is in the air 3.0 m"),  # any height counts
     ([(2, (2.0, 0.0, 5.0)), (3, (1.0, 0.0, 20.0)), (4, (0.5, 0.0, 5.0))],
      "agent 4 is in the air 0.5 m"),  # the nearest aside is named
     ([(5, (10.0, 10.0, 1.0))], "")],
)
def test_takeoff_blocker_names_the_nearest_peer_over_the_spot(
    peers: list[tuple[int, tuple[float, float, float]]], reason: str
) -> None:
    blocker = takeoff_blocker((0.0, 0.0, 0.0), peers)
    if not reason:
        assert blocker == ""
    else:
        assert blocker == f"takeoff refused: {reason} from this spot (clearance 3 m)"


def test_takeoff_blocker_without_an_own_position_blocks_nothing() -> None:
    assert takeoff_blocker(None, [(2, (0.0, 0.0, 5.0))]) == ""
    assert takeoff_blocker((0.0, 0.0, 0.0), [(2, (4.0, 0.0, 5.0))], clearance=5.0) != ""


def test_the_clamps_norm_and_finite_test_are_numpy_s() -> None:
    """`clamp_norm` and `clamp_acceleration` read a vector's norm and finiteness without
    `np.linalg.norm` and `np.isfinite`, with the same results to the bit."""
    from visswarm_fly.decisions.safety import _finite, _norm

    rng = np.random.default_rng(2)
    vectors = rng.normal(0.0, 1.0, (20000, 3)) * 10.0 ** rng.uniform(-4.0, 4.0, (20000, 1))
    for v in vectors:
        assert _norm(v) == float(np.linalg.norm(v))
    for v in ([0.0, math.nan, 1.0], [math.inf, 0.0, 0.0], [1.0, 2.0, 3.0], [0.0, 0.0, -math.inf]):
        a = np.array(v)
        assert _finite(a) == bool(np.all(np.isfinite(a)))
