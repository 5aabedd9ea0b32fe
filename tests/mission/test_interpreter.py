"""The mission interpreter (pure): the start, what each step sends to whom, and the order in
which steps fire given the mission time, the drawn swarm and the agents' states."""

from __future__ import annotations

import pytest

from visswarm_fly.mission.interpreter import START_NAME, MissionInterpreter, sends_for
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.mission.schema import (
    LandAction,
    ReleaseAction,
    SpeedAction,
    SwarmAction,
    TakeoffAction,
    TargetAction,
)
from visswarm_fly.orders import Swarm, order_fields

P = (1.0, 2.0, 10.0)
D = (0.0, 1.0, 0.0)

MISSION = parse_mission(
    {
        "name": "t",
        "swarm": {"agents": 3, "radius": 0.5,
                  "start": {"positions": [[0, 0, 10], [6, 0, 10], [12, 0, 10]]}},
        "steps": [
            {"at": 0.0, "name": "take off", "takeoff": {"agents": "all", "altitude": 10.0}},
            {"at": 0.0, "name": "followers", "release": {"agents": "all"}},
            {"after": 5.0, "target": {"agents": [1], "position": [0.0, 30.0, 10.0]}},
            {"until": {"com_within": 1.0, "timeout": 60.0}, "land": {"agents": "all"}},
        ],
    },
    "test.yaml",
)
HOLDING = {1: "hold", 2: "hold", 3: "hold"}
SWARMING = {1: "swarm", 2: "swarm", 3: "swarm"}


@pytest.mark.parametrize(
    ("action", "states", "expected"),
    [
        (TargetAction((1, 2), position=P), {}, [("target", (1, 2), {"position": P})]),
        (TargetAction((1, 2), here=True), {}, [("target", (1, 2), {"here": True})]),
        (TargetAction((3,), direction=D), {}, [("direction", (3,), {"direction": D})]),
        (ReleaseAction((2,)), {}, [("release", (2,), {})]),
        (SpeedAction((1,), True, 2.0), {}, [("speed", (1,), {"on": True, "speed": 2.0})]),
        (SpeedAction((1,), False), {}, [("speed", (1,), {"on": False})]),
        (SwarmAction((1, 2, 3), False), {}, [("swarm", (1, 2, 3), {"on": False})]),
        (LandAction((1, 2, 3)), {}, [("land", (1, 2, 3), {})]),
        # takeoff reaches the agents on the ground (or not heard of) only
        (TakeoffAction((1, 2, 3), 10.0), {1: "hold", 2: "landing", 3: "idle"},
         [("takeoff", (3,), {"altitude": 10.0})]),
        (TakeoffAction((1, 2), 10.0), {1: "swarm", 2: "taking_off"}, []),
        (TakeoffAction((1, 2), 10.0), {1: None}, [("takeoff", (1, 2), {"altitude": 10.0})]),
    ],
)
def test_sends_for_each_action(action: object, states: dict, expected: list[tuple]) -> None:  # type: ignore[type-arg]
    sends = sends_for(action, states)  # type: ignore[arg-type]
    assert [(s.kind, s.agents, order_fields(s.order)) for s in sends] == expected


def test_the_start_switches_every_agent_s_swarm_on() -> None:
    interpreter = MissionInterpreter(MISSION)
    start = interpreter.start()
    assert (start.step, start.time, start.how, start.index, start.name) == (
        None, 0.0, "start", None, START_NAME
    )
    assert [(s.order, s.agents) for s in start.sends] == [(Swarm(True), (1, 2, 3))]
    assert interpreter.started and interpreter.next_index == 0


def test_steps_fire_in_order_with_their_requests() -> None:
    interpreter = MissionInterpreter(MISSION)
    interpreter.start()
    at_zero = interpreter.due(0.0, (6.0, 0.0, 10.0), 0.0, SWARMING)
    # the takeoff fires (a step is a step) but reaches no one: everyone is in the air
    assert [(o.index, o.how, o.name, len(o.sends)) for o in at_zero] == [
        (0, "at", "take off", 0), (1, "at", "followers", 1)
    ]
    assert interpreter.due(4.9, (6.0, 0.0, 10.0), 0.0, SWARMING) == []
    target = interpreter.due(5.0, (6.0, 0.0, 10.0), 0.0, SWARMING)
    assert [(o.index, o.how, o.sends[0].kind, o.sends[0].agents) for o in target] == [
        (2, "after", "target", (1,))
    ]
    assert interpreter.due(20.0, (6.0, 0.0, 10.0), 0.0, SWARMING) == []  # 30 m away
    near = interpreter.due(21.0, (0.5, 30.0, 10.0), 0.0, SWARMING)
    assert [(o.index, o.how, o.time) for o in near] == [(3, "condition", 21.0)]
    assert interpreter.finished


def test_without_a_drawn_swarm_no_condition_holds() -> None:
    interpreter = MissionInterpreter(MISSION)
    interpreter.due(0.0, None, None, HOLDING)
    interpreter.due(5.0, None, None, HOLDING)
    assert interpreter.due(64.9, None, None, HOLDING) == []
    assert [o.how for o in interpreter.due(65.0, None, None, HOLDING)] == ["timeout"]


def test_takeoff_reaches_agents_on_the_ground() -> None:
    interpreter = MissionInterpreter(MISSION)
    orders = interpreter.due(0.0, None, None, {1: "idle", 2: "hold", 3: "idle"})
    assert [(s.kind, s.agents) for s in orders[0].sends] == [("takeoff", (1, 3))]
