"""The ground station's pure decisions: readiness, start positions, and the mission-step
triggers fed from poses (what each step sends: tests/mission/test_interpreter.py)."""

from __future__ import annotations

import numpy as np

from visswarm_fly.fadar.messages import Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.ground import plan
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.mission.triggers import StepSequencer

MISSION = parse_mission(
    {
        "name": "t",
        "swarm": {"agents": 3, "radius": 0.5,
                  "start": {"positions": [[0, 0, 10], [6, 0, 10], [12, 0, 10]]}},
        "steps": [
            {"at": 0.0, "target": {"agents": "all", "position": [0.0, 30.0, 10.0]}},
            {"until": {"com_within": 1.0, "speed_below": 0.3, "timeout": 60.0},
             "release": {"agents": [2]}},
            {"after": 5.0, "land": {"agents": "all"}},
        ],
    },
    "test.yaml",
)


def status(agent_id: int, state: str = "idle", settings: str | None = None, **kw: object) -> Status:
    digest = MISSION.settings_hash(agent_id) if settings is None else settings
    return Status(id=agent_id, seq=1, stamp=1.0, state=state, settings_hash=digest, **kw)  # type: ignore[arg-type]


def pose(
    agent_id: int, position: tuple[float, float, float], velocity=(0.0, 0.0, 0.0)
) -> Neighbour:  # type: ignore[no-untyped-def]
    return Neighbour(agent_id, 0, position, velocity, 1.0, 1.0, 6)


def test_ready_only_when_everyone_is_alive_idle_and_agrees() -> None:
    statuses = {i: status(i) for i in (1, 2, 3)}
    assert plan.readiness_problems(MISSION, {1, 2, 3}, statuses) == []
    assert plan.readiness_problems(MISSION, {1, 2}, statuses) == ["agent 3: not alive"]
    assert plan.readiness_problems(MISSION, {1, 2, 3}, {**statuses, 2: None}) == [
        "agent 2: no status"
    ]
    disagree = plan.readiness_problems(MISSION, {1, 2, 3}, {**statuses, 3: status(3, settings="x")})
    assert len(disagree) == 1 and "agent 3: settings x != mission" in disagree[0]
    flying = plan.readiness_problems(MISSION, {1, 2, 3}, {**statuses, 1: status(1, "hold")})
    assert flying == ["agent 1: state hold, not on the ground"]


def test_state_problems_name_the_error() -> None:
    statuses = {1: status(1, "hold"), 2: status(2, "idle", last_error="arming refused"), 3: None}
    problems = plan.state_problems((1, 2, 3), statuses, frozenset({"hold"}))
    assert problems == ["agent 2: idle (arming refused)", "agent 3: no status"]


def test_start_positions_reached() -> None:
    there = {1: pose(1, (0.2, 0.0, 10.1)), 2: pose(2, (6.0, 0.3, 9.9)), 3: pose(3, (12, 0, 10))}
    assert plan.start_problems(MISSION, there, 1.0, 0.5) == []
    moving = {**there, 3: pose(3, (12.0, 0.0, 10.0), (1.0, 0.0, 0.0))}
    assert plan.start_problems(MISSION, moving, 1.0, 0.5) == [
        "agent 3: 0.0 m from start at 1.0 m/s"
    ]
    far = {**there, 2: pose(2, (6.0, 5.0, 10.0)), 1: None}
    assert plan.start_problems(MISSION, far, 1.0, 0.5) == [  # type: ignore[arg-type]
        "agent 1: no pose",
        "agent 2: 5.0 m from start at 0.0 m/s",
    ]


P, D = (1.0, 2.0, 3.0), (0.0, 1.0, 0.0)


def test_triggers_fed_from_received_poses() -> None:
    # The mission interpreter's StepSequencer, fed the way the ground station feeds it.
    sequencer = StepSequencer(MISSION.steps)
    far = [pose(1, (0, 0, 10)), pose(2, (6, 0, 10)), pose(3, (12, 0, 10))]
    com, speed = plan.swarm_state(far)
    assert np.allclose(com, (6.0, 0.0, 10.0)) and speed == 0.0  # type: ignore[arg-type]
    assert [f.how for f in sequencer.due(0.0, com, speed)] == ["at"]
    assert sequencer.due(10.0, com, speed) == []  # COM 30 m from the target
    near = [pose(i, (x, 30.0, 10.0), (0.1, 0.0, 0.0)) for i, x in ((1, -1.0), (2, 0.0), (3, 1.0))]
    com, speed = plan.swarm_state(near)
    fired = sequencer.due(20.0, com, speed)
    assert [(f.step.index, f.how) for f in fired] == [(1, "condition")]
    assert sequencer.due(24.9, com, speed) == []
    assert [f.step.index for f in sequencer.due(25.0, com, speed)] == [2]
    assert sequencer.finished
    assert plan.swarm_state([]) == (None, None)


def test_until_times_out_without_poses() -> None:
    sequencer = StepSequencer(MISSION.steps)
    sequencer.due(0.0, None, None)
    assert sequencer.due(59.0, None, None) == []
    assert [f.how for f in sequencer.due(60.0, None, None)] == ["timeout"]


def test_interrupt_reactions() -> None:
    def react(can_ask: bool, first: bool, asking: bool = False, leaving: bool = False) -> str:
        return plan.interrupt_reaction(can_ask=can_ask, first=first, asking=asking,
                                       leaving=leaving)

    assert react(can_ask=True, first=True) == "ask"  # a terminal: land or hold?
    assert react(can_ask=True, first=False, asking=True) == "land now"  # Ctrl-C at the question
    assert react(can_ask=True, first=False) == "land"  # after holding
    assert react(can_ask=False, first=True) == "land"  # SIGTERM / no terminal
    assert react(can_ask=False, first=False, leaving=True) == "leave now"
    assert react(can_ask=True, first=True, leaving=True) == "leave now"


def test_the_metrics_are_of_one_instant() -> None:
    """Agent 1's latest pose is 0.3 s old, moving east at 2 m/s; agent 2's is fresh, 5 m
    east of where 1 was: at this instant they are 4.4 m apart, not 5. A pose older than
    the horizon (by its stamp) is taken where it was shared."""
    wall = 1000.0
    one = Neighbour(1, 7, (0.0, 0.0, 10.0), (2.0, 0.0, 0.0), wall - 0.3, 50.0, 3)
    two = Neighbour(2, 9, (5.0, 0.0, 10.0), (0.0, 0.0, 0.0), wall, 50.1, 3)
    now = plan.at_one_instant([one, two], wall)
    assert np.allclose(now, [[0.6, 0.0, 10.0], [5.0, 0.0, 10.0]])
    old = Neighbour(1, 7, (0.0, 0.0, 10.0), (2.0, 0.0, 0.0), wall - 2.0, 50.0, 3)
    assert np.allclose(plan.at_one_instant([old], wall), [[0.0, 0.0, 10.0]])
