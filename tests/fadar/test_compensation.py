"""Latency compensation: neighbours drawn at shared position + velocity × age, up to a horizon."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.fadar.compensation import (
    BeyondHorizon,
    acceleration,
    compensate,
    draw_neighbours,
)
from visswarm_fly.fadar.geodesy import enu_to_geodetic
from visswarm_fly.fadar.messages import Pose
from visswarm_fly.fadar.neighbour_table import Neighbour, NeighbourTable
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.mission.schema import Origin

ORIGIN = Origin()
WALL = 1.7e9


def test_each_position_moves_by_its_velocity_over_its_age() -> None:
    c = compensate(
        [[0.0, 0.0, 10.0], [5.0, 0.0, 10.0]],
        [[1.0, 2.0, 0.0], [0.0, -4.0, 0.5]],
        [99.75, 99.9],
        now=100.0,
        horizon=0.5,
    )
    np.testing.assert_allclose(c.ages, [0.25, 0.1])
    np.testing.assert_allclose(c.positions, [[0.25, 0.5, 10.0], [5.0, -0.4, 10.05]])
    assert c.kept.tolist() == [True, True]


def test_older_than_the_horizon_is_not_drawn_and_the_future_is_age_zero() -> None:
    c = compensate(
        [[0.0, 0.0, 0.0]] * 3, [[1.0, 0.0, 0.0]] * 3, [99.4, 99.5, 100.2], now=100.0, horizon=0.5
    )
    assert c.kept.tolist() == [False, True, True]  # 0.6 s > 0.5; 0.5 s is still in
    np.testing.assert_allclose(c.ages, [0.6, 0.5, 0.0])
    np.testing.assert_allclose(c.positions[:, 0], [0.0, 0.5, 0.0])


def test_off_draws_the_shared_positions_whatever_their_age() -> None:
    c = compensate([[1.0, 2.0, 3.0]], [[9.0, 9.0, 9.0]], [90.0], now=100.0, horizon=0.5, on=False)
    assert c.kept.tolist() == [True]
    np.testing.assert_array_equal(c.positions, [[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(c.ages, [10.0])


def test_no_neighbours() -> None:
    c = compensate(np.zeros((0, 3)), np.zeros((0, 3)), [], now=1.0, horizon=0.5)
    assert c.positions.shape == (0, 3) and c.kept.shape == (0,)


def test_each_left_out_pose_counts_once() -> None:
    counter = BeyondHorizon()
    assert counter.seen(2, 7) and not counter.seen(2, 7)
    assert counter.seen(3, 7) and counter.seen(2, 8)


def _pose(
    agent_id: int,
    seq: int,
    enu: tuple[float, float, float],
    vel_ned: tuple[float, float, float],
    stamp: float,
) -> Pose:
    lat, lon, alt = enu_to_geodetic(np.array(enu), ORIGIN)
    return Pose(id=agent_id, seq=seq, stamp=stamp, lat=float(lat), lon=float(lon), alt=float(alt),
                vel_ned=vel_ned, fix_type=6)


MISSION = parse_mission(
    {"swarm": {"agents": 3, "start": {"positions": [[0, 0, 10], [4, 0, 10], [0, 4, 10]]}}}, "m.yaml"
)


def test_the_controller_gets_the_extrapolated_positions() -> None:
    """Poses through the real table, compensated, into the agent's own controller: the
    acceleration is the one of the neighbours placed where they are now, not where shared."""
    table = NeighbourTable(ORIGIN, MISSION.agent_ids, own_id=1)
    # Agent 2 flies north at 2 m/s (NED), agent 3 east at 1 m/s, up at 0.5; poses 0.3 s old.
    table.offer(_pose(2, 1, (4.0, 0.0, 10.0), (2.0, 0.0, 0.0), WALL - 0.3), 50.0, WALL)
    table.offer(_pose(3, 1, (0.0, 4.0, 10.0), (0.0, 1.0, -0.5), WALL - 0.3), 50.0, WALL)
    drawn = draw_neighbours(table.drawn(50.0), WALL, horizon=0.5)
    assert drawn.ids == (2, 3) and drawn.beyond == ()
    expected = np.array([[4.0, 0.6, 10.0], [0.3, 4.0, 10.15]])
    np.testing.assert_allclose(drawn.positions, expected, atol=1e-6)  # geodesy round trip
    np.testing.assert_allclose(drawn.ages, [0.3, 0.3], atol=1e-6)  # unix s near 1.7e9

    def accel(neighbours: np.ndarray) -> np.ndarray:
        step = SwarmStep(MISSION, 1)
        step.start()
        step.set_target((0.0, 0.0, 10.0))
        return step.step((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), 0.0, neighbours, 1.0 / 30.0)

    np.testing.assert_array_equal(accel(drawn.positions), accel(drawn.positions.copy()))
    np.testing.assert_allclose(accel(drawn.positions), accel(expected), atol=1e-5)
    shared = table.positions(50.0)[1]
    assert np.linalg.norm(accel(drawn.positions) - accel(shared)) > 1e-3  # it makes a difference


def test_a_pose_beyond_the_horizon_is_left_out() -> None:
    table = NeighbourTable(ORIGIN, MISSION.agent_ids, own_id=1)
    table.offer(_pose(2, 1, (4.0, 0.0, 10.0), (0.0, 0.0, 0.0), WALL - 0.8), 50.0, WALL)
    table.offer(_pose(3, 1, (0.0, 4.0, 10.0), (0.0, 0.0, 0.0), WALL - 0.1), 50.0, WALL)
    drawn = draw_neighbours(table.drawn(50.0), WALL, horizon=0.5)
    assert drawn.ids == (3,) and drawn.beyond == (2,) and drawn.positions.shape == (1, 3)
    off = draw_neighbours(table.drawn(50.0), WALL, horizon=0.5, on=False)
    assert off.ids == (2, 3) and off.beyond == ()


def test_a_silent_peer_is_drawn_where_it_was_last_heard_whatever_its_age() -> None:
    """Agent 3 fell silent 5 s ago while flying east at 1 m/s (its autopilot holds it): drawn
    after the heard ones where its last pose put it, not moved, not counted in the ages."""
    table = NeighbourTable(ORIGIN, MISSION.agent_ids, own_id=1, silent_hold=60.0)
    table.offer(_pose(3, 1, (0.0, 4.0, 10.0), (0.0, 1.0, 0.0), WALL - 5.0), 45.0, WALL - 5.0)
    table.offer(_pose(2, 1, (4.0, 0.0, 10.0), (0.0, 0.0, 0.0), WALL - 0.1), 50.0, WALL)
    drawn = draw_neighbours(table.drawn(50.0), WALL, 0.5, silent=table.silent(50.0))
    assert drawn.ids == (2, 3) and drawn.silent == (3,) and drawn.beyond == ()
    np.testing.assert_allclose(drawn.positions, [[4.0, 0.0, 10.0], [0.0, 4.0, 10.0]], atol=1e-6)
    assert drawn.ages.shape == (1,)


@pytest.mark.parametrize("on", [True, False])
def test_the_first_order_draw_is_compensate_s_to_the_bit(on: bool) -> None:
    """Peers drawn one at a time (`draw_neighbours` without accelerations) land exactly where
    `compensate`'s arrays put them, ages and all, whatever their ages."""
    rng = np.random.default_rng(11)
    for trial in range(200):
        peers = [
            Neighbour(
                id=k + 1,
                seq=1,
                position=tuple(rng.normal(0.0, 50.0, 3).tolist()),
                velocity=tuple(rng.normal(0.0, 3.0, 3).tolist()),
                stamp=WALL + float(rng.uniform(-1.0, 0.3)),
                received=0.0,
                fix_type=6,
            )
            for k in range(int(rng.integers(0, 8)))
        ]
        positions, velocities = [n.position for n in peers], [n.velocity for n in peers]
        c = compensate(positions, velocities, [n.stamp for n in peers], WALL, 0.5, on)
        drawn = draw_neighbours(peers, WALL, 0.5, on)
        assert drawn.positions.tobytes() == c.positions[c.kept].tobytes(), trial
        assert drawn.ages.tobytes() == c.ages[c.kept].tobytes(), trial
        assert drawn.beyond == tuple(n.id for n, k in zip(peers, c.kept, strict=True) if not k)


@pytest.mark.parametrize("horizon", [0.1, 0.5, 2.0])
def test_a_fresh_pose_is_drawn_where_shared(horizon: float) -> None:
    c = compensate([[1.0, 1.0, 1.0]], [[3.0, 3.0, 3.0]], [100.0], now=100.0, horizon=horizon)
    np.testing.assert_array_equal(c.positions, [[1.0, 1.0, 1.0]])


def test_the_control_loop_draws_compensated_neighbours_and_counts_the_old_ones() -> None:
    """The agent's own tick path (`ControlLoop._neighbours`, on the swarm's clock)."""
    from visswarm_fly.agent.clock import SwarmClock
    from visswarm_fly.agent.control_loop import ControlLoop
    from visswarm_fly.agent.run_log import RunLog
    from visswarm_fly.agent.vehicle_authority import VehicleAuthority
    from visswarm_fly.decisions.lifecycle import Lifecycle

    table = NeighbourTable(ORIGIN, MISSION.agent_ids, own_id=1)
    vehicle = SimpleNamespace(authority=VehicleAuthority())  # what the loop reads of its port
    loop = ControlLoop(1, MISSION, Lifecycle(), vehicle, table, None, None, None,  # type: ignore[arg-type]
                       RunLog(None, 1), 30.0, SwarmClock("host", host=lambda: WALL))
    table.offer(_pose(2, 1, (4.0, 0.0, 10.0), (2.0, 0.0, 0.0), WALL - 0.25), 50.0, WALL)
    table.offer(_pose(3, 1, (0.0, 4.0, 10.0), (0.0, 0.0, 0.0), WALL - 0.75), 50.0, WALL)
    for _ in range(3):  # every tick leaves agent 3 out; its pose is counted once
        drawn = loop._neighbours(50.1)
    assert drawn.ids == (2,)
    np.testing.assert_allclose(drawn.positions, [[4.0, 0.5, 10.0]], atol=1e-6)
    assert dict(table.dropped) == {"beyond_horizon": 1}  # status: pose.beyond_horizon
    ages = loop.neighbour_ages  # agent 2's pose on each of the 3 ticks (the run's summary)
    assert ages.count == 3 and ages.percentile(0) == pytest.approx(0.25, abs=ages.resolution)


# ------------------------------------------------------------------ second order


def test_acceleration_is_the_velocity_change_over_the_stamps_clamped_and_windowed() -> None:
    a = acceleration(
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]],
        [10.0, 10.0, 10.0, 10.0, 10.0],
        [[0.1, -0.15, 0.0], [1.0, 1.0, 0.0], [3.0, 4.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
        [10.1, 10.5, 10.5, 10.6, 10.0],
        limit=2.0,
    )
    np.testing.assert_allclose(a[0], [1.0, -1.5, 0.0])  # (0.1, -0.15) / 0.1 s
    np.testing.assert_allclose(a[1], [0.0, 2.0, 0.0])  # 1 m/s in 0.5 s: the window's edge
    np.testing.assert_allclose(a[2], [1.2, 1.6, 0.0])  # (6, 8) m/s² clamped to norm 2
    np.testing.assert_array_equal(a[3:], np.zeros((2, 3)))  # 0.6 s apart; the same stamp


def test_with_accelerations_each_moves_by_half_of_them_times_the_age_squared() -> None:
    c = compensate([[0.0, 0.0, 10.0], [0.0, 0.0, 10.0]], [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
                   [99.6, 99.0], now=100.0, horizon=0.5,
                   accelerations=[[0.0, 2.0, 0.0], [9.0, 9.0, 9.0]])
    np.testing.assert_allclose(c.positions[0], [0.4, 0.16, 10.0])  # v t + a t² / 2, t = 0.4 s
    assert c.kept.tolist() == [True, False]
    np.testing.assert_array_equal(c.positions[1], [0.0, 0.0, 10.0])  # beyond: not moved
    off = compensate([[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], [99.6], 100.0, 0.5, on=False,
                     accelerations=[[5.0, 0.0, 0.0]])
    np.testing.assert_array_equal(off.positions, [[0.0, 0.0, 0.0]])


def test_a_turning_peer_is_drawn_where_it_is_now_not_on_its_old_tangent() -> None:
    """Agent 2 turns (its north velocity grows 1 m/s² in NED, east in ENU) under a link that
    delivers its poses 0.4 s late: second order draws it at its true position, first order
    0.08 m behind; accelerations come from consecutive poses through the real table."""
    table = NeighbourTable(ORIGIN, MISSION.agent_ids, own_id=1)

    def true(t: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        return (4.0 + 0.5 * t * t, 2.0 * t, 10.0), (t, 2.0, 0.0)  # ENU m, m/s

    for seq, t in enumerate([0.0, 0.1, 0.2]):
        (e, n, u), (ve, vn, vu) = true(t)
        table.offer(_pose(2, seq + 1, (e, n, u), (vn, ve, -vu), WALL + t), 50.0 + t, WALL + t)
    peer = table.drawn(50.2)[0]
    assert peer.previous_stamp == WALL + 0.1 and peer.stamp == WALL + 0.2
    np.testing.assert_allclose(peer.previous_velocity, [0.1, 2.0, 0.0], atol=1e-9)
    now = WALL + 0.6
    second = draw_neighbours(table.drawn(50.6), now, horizon=0.5, second_order=True,
                             acceleration_limit=3.0)
    first = draw_neighbours(table.drawn(50.6), now, horizon=0.5)
    np.testing.assert_allclose(second.positions[0], true(0.6)[0], atol=1e-5)
    behind = np.linalg.norm(first.positions[0] - np.array(true(0.6)[0]))
    assert behind == pytest.approx(0.08, abs=1e-4)


def test_no_acceleration_across_a_restart_of_the_peer() -> None:
    """A pose from a new boot of the sender (secure mode: another `origin`) is not compared
    with the old boot's last one; nor is a peer's first pose."""
    table = NeighbourTable(ORIGIN, MISSION.agent_ids, own_id=1)

    def drawn_at(now: float) -> np.ndarray:  # 0.4 s after the newest pose
        return draw_neighbours(table.drawn(now), WALL + now - 50.0 + 0.4, horizon=0.5,
                               second_order=True).positions

    table.offer(_pose(2, 5, (4.0, 0.0, 10.0), (0.0, 0.0, 0.0), WALL), 50.0, WALL, b"boot-1")
    assert table.latest(2).previous_stamp == -np.inf  # type: ignore[union-attr]
    np.testing.assert_allclose(drawn_at(50.0), [[4.0, 0.0, 10.0]], atol=1e-6)
    table.offer(_pose(2, 1, (4.0, 0.0, 10.0), (1.0, 0.0, 0.0), WALL + 0.1), 50.1, WALL + 0.1,
                b"boot-2")
    np.testing.assert_allclose(drawn_at(50.1), [[4.0, 0.4, 10.0]], atol=1e-5)  # first order
    table.offer(_pose(2, 2, (4.0, 0.0, 10.0), (1.2, 0.0, 0.0), WALL + 0.2), 50.2, WALL + 0.2,
                b"boot-2")
    # north (ENU y) 1.2 m/s × 0.4 s + ½ × 2 m/s² × 0.4² s²
    np.testing.assert_allclose(drawn_at(50.2), [[4.0, 0.64, 10.0]], atol=1e-4)
