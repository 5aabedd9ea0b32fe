"""Latency compensation: neighbours drawn at shared position + velocity × age, up to a horizon."""

from __future__ import annotations

import numpy as np
import pytest

from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.fadar.compensation import BeyondHorizon, compensate, draw_neighbours
from visswarm_fly.fadar.geodesy import enu_to_geodetic
from visswarm_fly.fadar.messages import Pose
from visswarm_fly.fadar.neighbour_table import NeighbourTable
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
                vel_ned=vel_ned, fix_type=6)  # fmt: skip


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
        step.start((0.0, 0.0, 10.0))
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


@pytest.mark.parametrize("horizon", [0.1, 0.5, 2.0])
def test_a_fresh_pose_is_drawn_where_shared(horizon: float) -> None:
    c = compensate([[1.0, 1.0, 1.0]], [[3.0, 3.0, 3.0]], [100.0], now=100.0, horizon=horizon)
    np.testing.assert_array_equal(c.positions, [[1.0, 1.0, 1.0]])


def test_the_control_loop_draws_compensated_neighbours_and_counts_the_old_ones() -> None:
    """The agent's own tick path (`ControlLoop._neighbours`, on the swarm's clock)."""
    from visswarm_fly.agent.clock import SwarmClock
    from visswarm_fly.agent.control_loop import ControlLoop
    from visswarm_fly.agent.lifecycle import Lifecycle
    from visswarm_fly.agent.run_log import RunLog

    table = NeighbourTable(ORIGIN, MISSION.agent_ids, own_id=1)
    loop = ControlLoop(1, MISSION, Lifecycle(), None, table, None, None, None,  # type: ignore[arg-type]
                       RunLog(None, 1), 30.0, SwarmClock("host", host=lambda: WALL))  # fmt: skip
    table.offer(_pose(2, 1, (4.0, 0.0, 10.0), (2.0, 0.0, 0.0), WALL - 0.25), 50.0, WALL)
    table.offer(_pose(3, 1, (0.0, 4.0, 10.0), (0.0, 0.0, 0.0), WALL - 0.75), 50.0, WALL)
    for _ in range(3):  # every tick leaves agent 3 out; its pose is counted once
        drawn = loop._neighbours(50.1)
    assert drawn.ids == (2,)
    np.testing.assert_allclose(drawn.positions, [[4.0, 0.5, 10.0]], atol=1e-6)
    assert dict(table.dropped) == {"beyond_horizon": 1}  # status: pose.beyond_horizon
    ages = loop.neighbour_ages  # agent 2's pose on each of the 3 ticks (the run's summary)
    assert ages.count == 3 and ages.percentile(0) == pytest.approx(0.25, abs=ages.resolution)
