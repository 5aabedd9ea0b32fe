"""`--agents N`: re-gridding with the mission's spacing and centre."""

from __future__ import annotations

import numpy as np
import pytest

from tests.sim.missions import make_mission
from visswarm_fly.errors import InputError
from visswarm_fly.sim.agent_count import grid_positions, with_agent_count


def test_layered_grid_becomes_near_cubic_and_stays_centred() -> None:
    p = np.array(grid_positions(200, (3, 3, 3), 6.0, (0.0, 0.0, 20.0)))
    assert p.shape == (200, 3)
    assert [len(np.unique(p[:, k])) for k in range(3)] == [6, 6, 6]  # 6x6x6 box, partly filled
    np.testing.assert_allclose(np.unique(p[:, 0]), -15.0 + 6.0 * np.arange(6))
    assert np.unique(p, axis=0).shape[0] == 200
    np.testing.assert_allclose(p[:, :2].min(axis=0), -p[:, :2].max(axis=0))  # centred in x, y


def test_flat_grid_stays_flat_and_a_line_stays_a_line() -> None:
    flat = np.array(grid_positions(10, (5, 5, 1), 6.0, (1.0, 2.0, 10.0)))
    assert np.all(flat[:, 2] == 10.0) and [len(np.unique(flat[:, k])) for k in (0, 1)] == [4, 3]
    line = np.array(grid_positions(7, (5, 1, 1), 6.0, (0.0, 0.0, 10.0)))
    assert np.all(line[:, 1:] == [0.0, 10.0]) and np.allclose(np.diff(line[:, 0]), 6.0)


def test_steps_for_all_stay_for_all_and_id_lists_are_cut() -> None:
    mission = make_mission(
        steps=[
            {"at": 0.0, "target": {"agents": "all", "position": [1.0, 0.0, 10.0]}},
            {"at": 1.0, "release": {"agents": [2, 4]}},
        ],
        groups=[{"agents": [4], "controller": {"drag": 0.3}}],
    )
    raw = {"grid": {"shape": [2, 2, 1], "spacing": 6.0, "center": [0.0, 0.0, 10.0]}}
    more = with_agent_count(mission, 9, raw)
    assert more.swarm.agents == 9 and len(more.swarm.start_positions) == 9
    assert more.steps[0].action.agents == tuple(range(1, 10))
    fewer = with_agent_count(mission, 3, raw)
    assert fewer.steps[0].action.agents == (1, 2, 3)
    assert fewer.steps[1].action.agents == (2,)
    assert fewer.groups == ()


def test_positions_start_keeps_the_first_rows_and_refuses_more() -> None:
    mission = make_mission(
        swarm={"agents": 3, "start": {"positions": [[0, 0, 5], [6, 0, 5], [12, 0, 5]]}}
    )
    raw = {"positions": [[0, 0, 5], [6, 0, 5], [12, 0, 5]]}
    assert with_agent_count(mission, 2, raw).swarm.start_positions == ((0, 0, 5), (6, 0, 5))
    with pytest.raises(InputError, match="--agents"):
        with_agent_count(mission, 4, raw)
