"""The simulator's agents go through the onboard agent's lifecycle: a request flight would
refuse is refused in sim too, with the lifecycle's reason, in summary.json `refused` and
a warning line of `visswarm-fly sim` (the flight side: tests/parity/test_refusal_flight.py)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.sim.missions import make_mission, mission_data, simulate, write_mission
from visswarm_fly.cli import main
from visswarm_fly.decisions.lifecycle import Lifecycle, Request, State
from visswarm_fly.mission.schema import Mission
from visswarm_fly.orders import Direction, Land, Release, Speed, Swarm, Takeoff, Target, order_of
from visswarm_fly.sim.runner import Simulation

TARGET_WHILE_HOLDING = [
    {"at": 1.0, "name": "swarm off", "swarm": {"agents": "all", "state": "off"}},
    {"at": 2.0, "name": "too early", "target": {"agents": [1, 2], "position": [5.0, 5.0, 10.0]}},
    {"at": 3.0, "name": "swarm on", "swarm": {"agents": "all", "state": "on"}},
]


def _reason(state: State, request: Request) -> str:
    decision = Lifecycle(state).request(request)
    assert not decision.accepted
    return decision.reason


def test_a_target_while_holding_is_refused_with_the_lifecycle_s_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_mission(tmp_path / "m.yaml", mission_data(sim={"duration": 6.0},
                                                          steps=TARGET_WHILE_HOLDING))
    assert main(["sim", str(path), "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    reason = _reason(State.HOLD, Request(Target((5.0, 5.0, 10.0))))
    assert reason == "target only with the swarm on, state is hold"
    assert summary["refused"] == [
        {"t": 2.0, "step": 1, "name": "too early", "agent": a, "kind": "target", "reason": reason}
        for a in (1, 2)
    ]
    assert [s["index"] for s in summary["steps_fired"]] == [0, 1, 2]  # the steps still fire
    err = capsys.readouterr().err
    assert f"step 1 (too early): target refused by agent(s) 1, 2: {reason}" in err


@pytest.mark.parametrize(
    ("steps", "state", "asked"),
    [
        # release and speed only with the swarm on
        ([{"at": 0.5, "swarm": {"agents": [3], "state": "off"}},
          {"at": 1.0, "release": {"agents": [3]}}], State.HOLD, Request(Release())),
        ([{"at": 0.5, "swarm": {"agents": [3], "state": "off"}},
          {"at": 1.0, "speed": {"agents": [3], "state": "on"}}],
         State.HOLD, Request(Speed(True))),
        ([{"at": 0.5, "swarm": {"agents": [3], "state": "off"}},
          {"at": 1.0, "target": {"agents": [3], "direction": [1.0, 0.0, 0.0]}}],
         State.HOLD, Request(Direction((1.0, 0.0, 0.0)))),
        # land only in the air: a second land once on the ground (12 s after the first)
        ([{"at": 0.0, "land": {"agents": [3]}}, {"at": 14.0, "land": {"agents": [3]}}],
         State.IDLE, Request(Land())),
        # swarm on only from hold, goto or failsafe: not while landing
        ([{"at": 0.0, "land": {"agents": [3]}},
          {"at": 1.0, "swarm": {"agents": [3], "state": "on"}}],
         State.LANDING, Request(Swarm(True))),
    ],
)
def test_each_lifecycle_rule_refuses_in_sim(
    tmp_path: Path,
    steps: list[dict],
    state: State,
    asked: Request,  # type: ignore[type-arg]
) -> None:
    outcome = simulate(tmp_path, make_mission(sim={"duration": 16.0}, steps=steps))
    refused = outcome.summary["refused"]
    assert [(r["step"], r["agent"], r["kind"]) for r in refused] == [(1, 3, asked.kind)]
    assert refused[0]["reason"] == _reason(state, asked)


def _start_of_four(steps: list[dict[str, Any]]) -> Mission:
    return make_mission(sim={"duration": 2.0}, steps=steps, swarm={
        "agents": 4, "radius": 0.5, "start": {
            "grid": {"shape": [2, 2, 1], "spacing": 6.0, "center": [0.0, 0.0, 10.0]},
            "jitter": 0.3}})


def test_swarm_on_at_the_start_leaves_every_agent_without_a_target(tmp_path: Path) -> None:
    simulation = Simulation(_start_of_four([]), tmp_path / "run", plots=False)
    outcome = simulation.run()
    assert outcome.summary["refused"] == []
    augmented = simulation.groups[0].controller.augmented
    assert not augmented.has_target.any() and not augmented.has_direction.any()
    assert {str(life.state) for life in simulation.agents.lives} == {"swarm"}


def test_a_target_here_at_the_start_holds_each_agent_s_own_position(tmp_path: Path) -> None:
    steps = [{"at": 0.0, "target": {"agents": [1, 3], "position": "here"}}]
    simulation = Simulation(_start_of_four(steps), tmp_path / "run", plots=False)
    starts = simulation.body.p.copy()
    outcome = simulation.run()
    assert outcome.summary["refused"] == []
    augmented = simulation.groups[0].controller.augmented
    assert augmented.has_target.tolist() == [True, False, True, False]
    np.testing.assert_allclose(augmented.targets[[0, 2]], starts[[0, 2]])  # jittered starts


def test_each_accepted_effect_sets_the_motion_mode() -> None:
    from visswarm_fly.mission.interpreter import Order, Send
    from visswarm_fly.sim import agents as sa

    agents = sa.SimAgents((1, 2))
    apart = np.array([[0.0, 0.0, 10.0], [10.0, 0.0, 10.0]])  # m ENU: no takeoff clearance issue

    def order(kind: str, who: tuple[int, ...], **fields: Any) -> list[sa.Control]:
        return agents.carry_out(Order(None, 0.0, "start", (Send(order_of(kind, **fields), who),)),
                                apart)

    assert list(agents.mode) == [sa.HOVER, sa.HOVER]  # the start: in the air, holding
    calls = order("swarm", (1, 2), on=True)
    assert [(type(c.effect).__name__, list(c.index)) for c in calls] == [("SwarmOn", [0, 1])]
    assert list(agents.mode) == [sa.SWARM, sa.SWARM]
    calls = order("target", (2,), position=(1.0, 2.0, 3.0))
    assert [(type(c.effect).__name__, list(c.index)) for c in calls] == [("SetTarget", [1])]
    assert order("swarm", (1,), on=False) == [] and agents.mode[0] == sa.HOVER
    assert order("goto", (1,), position=(5.0, 0.0, 10.0)) == []
    assert agents.mode[0] == sa.GOTO and tuple(agents.goto_to[0]) == (5.0, 0.0, 10.0)
    assert order("land", (1, 2)) == [] and list(agents.mode) == [sa.DESCEND, sa.DESCEND]
    agents.arrived(np.array([False, False]), np.array([True, True]))
    assert list(agents.mode) == [sa.GROUND, sa.GROUND]
    assert agents.states() == {1: "idle", 2: "idle"}
    assert order("takeoff", (1,), altitude=8.0) == [] and agents.mode[0] == sa.CLIMB
    agents.arrived(np.array([True, False]), np.array([False, False]))
    assert agents.states() == {1: "hold", 2: "idle"} and agents.mode[0] == sa.HOVER
    assert agents.refused == []


def test_a_takeoff_under_a_vehicle_in_the_air_is_refused_then_accepted_once_clear() -> None:
    from visswarm_fly.decisions.safety import takeoff_blocker
    from visswarm_fly.mission.interpreter import Order, Send
    from visswarm_fly.sim import agents as sa

    agents = sa.SimAgents((1, 2))
    takeoff = Order(None, 0.0, "start", (Send(Takeoff(5.0), (1,)),))
    assert agents.carry_out(Order(None, 0.0, "start", (Send(Land(), (1,)),)),
                            np.zeros((2, 3))) == []
    agents.arrived(np.array([False, False]), np.array([True, False]))  # 1 on the ground
    under = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 9.0]])  # 2 hovers 2.24 m aside, 9 m up
    assert agents.carry_out(takeoff, under) == []
    reason = takeoff_blocker(under[0], [(2, under[1])])
    assert reason == "takeoff refused: agent 2 is in the air 2.2 m from this spot (clearance 3 m)"
    assert [(r.agent, r.kind, r.reason) for r in agents.refused] == [(1, "takeoff", reason)]
    assert agents.states()[1] == "idle"
    clear = np.array([[0.0, 0.0, 0.0], [3.0, 0.5, 9.0]])  # 3.04 m aside
    agents.carry_out(takeoff, clear)
    assert agents.states()[1] == "taking_off" and agents.mode[0] == sa.CLIMB
    assert len(agents.refused) == 1


def test_a_takeoff_step_under_a_hovering_agent_is_refused_in_a_simulated_mission(
    tmp_path: Path,
) -> None:
    """Agent 3 lands under agent 1 (both hold after the start's swarm on), the mission takes
    it off again: refused with the lifecycle's reason, as an onboard agent refuses it."""
    swarm = {"agents": 4, "radius": 0.5, "start": {"positions": [
        [1.0, 0.0, 14.0], [20.0, 0.0, 10.0], [0.0, 0.0, 10.0], [20.0, 20.0, 10.0]]}}
    steps = [{"at": 0.0, "name": "all hold", "swarm": {"agents": "all", "state": "off"}},
             {"at": 0.5, "name": "3 lands", "land": {"agents": [3]}},
             {"at": 20.0, "name": "3 takes off", "takeoff": {"agents": [3], "altitude": 10.0}}]
    outcome = simulate(tmp_path, make_mission(sim={"duration": 22.0}, swarm=swarm, steps=steps))
    refused = outcome.summary["refused"]
    assert [(r["step"], r["agent"], r["kind"]) for r in refused] == [(2, 3, "takeoff")]
    assert refused[0]["reason"].startswith("takeoff refused: agent 1 is in the air 1.0 m")
