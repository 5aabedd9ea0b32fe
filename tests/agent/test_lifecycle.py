"""Every lifecycle transition and every refusal, from commands and vehicle events."""

from __future__ import annotations

import pytest

from visswarm_fly import orders
from visswarm_fly.decisions.lifecycle import (
    Goto,
    Hold,
    Land,
    Lifecycle,
    Release,
    Request,
    SetDirection,
    SetSpeed,
    SetTarget,
    State,
    StopCommanding,
    SwarmOff,
    SwarmOn,
    Takeoff,
    TargetHere,
)
from visswarm_fly.fadar.messages import mission_text_hash

MISSION_TEXT = "name: m\n"
HAND_OUT = orders.MissionHandOut(MISSION_TEXT, mission_text_hash(MISSION_TEXT))


def at(state: State) -> Lifecycle:
    return Lifecycle(state)


def test_full_flight_sequence() -> None:
    life = Lifecycle()
    d = life.request(Request(orders.Takeoff(10.0)))
    assert d.accepted and d.effects == (Takeoff(10.0),) and life.state is State.TAKING_OFF
    assert life.on_airborne().accepted and life.state is State.HOLD
    d = life.request(Request(orders.Goto((1.0, 2.0, 10.0))))
    assert d.effects == (Goto((1.0, 2.0, 10.0)),) and life.state is State.GOTO
    d = life.request(Request(orders.Swarm(True)))
    assert d.effects == (SwarmOn(),) and life.state is State.SWARM and life.swarm_on
    assert life.request(Request(orders.Target((5.0, 0.0, 10.0)))).effects == (
        SetTarget((5.0, 0.0, 10.0)),
    )
    assert life.request(Request(orders.Direction((1.0, 0.0, 0.0)))).effects == (
        SetDirection((1.0, 0.0, 0.0)),
    )
    assert life.request(Request(orders.Release())).effects == (Release(),)
    assert not life.has_target
    assert life.request(Request(orders.Speed(True, 2.0))).effects == (
        SetSpeed(True, 2.0),
    )
    assert life.speed_on
    d = life.request(Request(orders.Land()))
    assert d.effects == (Land(),) and life.state is State.LANDING
    assert life.on_landed().accepted and life.state is State.IDLE
    assert not life.speed_on and not life.has_target


@pytest.mark.parametrize(
    ("state", "request_", "reason_part"),
    [
        (State.TAKING_OFF, Request(orders.Takeoff(5.0)), "takeoff only from idle"),
        (State.SWARM, Request(orders.Takeoff(5.0)), "takeoff only from idle"),
        (State.IDLE, Request(orders.Takeoff(-1.0)), "positive altitude"),
        (State.IDLE, Request(orders.Hold()), "hold only in the air"),
        (State.IDLE, Request(orders.Land()), "land only in the air"),
        (State.IDLE, Request(orders.Abort()), "abort only in the air"),
        (State.IDLE, Request(orders.Goto((0.0, 0.0, 5.0))), "goto only from"),
        (State.TAKING_OFF, Request(orders.Goto((0.0, 0.0, 5.0))), "goto only from"),
        (State.LANDING, Request(orders.Goto((0.0, 0.0, 5.0))), "goto only from"),
        (State.IDLE, Request(orders.Swarm(True)), "swarm on only from"),
        (State.TAKING_OFF, Request(orders.Swarm(True)), "swarm on only from"),
        (State.LANDING, Request(orders.Swarm(True)), "swarm on only from"),
        (State.HOLD, Request(orders.Target((0.0, 0.0, 5.0))), "only with the swarm on"),
        (State.GOTO, Request(orders.Direction((1.0, 0.0, 0.0))), "only with the swarm on"),
        (State.HOLD, Request(orders.Release()), "only with the swarm on"),
        (State.IDLE, Request(orders.Speed(True)), "only with the swarm on"),
        (State.HOLD, Request(HAND_OUT), "only on the ground"),
    ],
)
def test_refusals_keep_state_and_say_why(state: State, request_: Request, reason_part: str) -> None:
    life = at(state)
    decision = life.request(request_)
    assert not decision.accepted
    assert reason_part in decision.reason
    assert decision.effects == ()
    assert life.state is state


@pytest.mark.parametrize("kind", ["takeoff", "goto", "swarm", "speed", "target", "direction"])
def test_an_order_without_the_fields_its_kind_needs_cannot_be_made(kind: str) -> None:
    with pytest.raises(ValueError, match=f"a {kind} order needs"):
        orders.order_of(kind)


def test_a_target_order_has_a_position_or_here_never_neither_nor_both() -> None:
    for position, here in ((None, False), ((0.0, 0.0, 5.0), True)):
        with pytest.raises(ValueError, match="exactly one of position and here"):
            orders.Target(position, here)


def test_an_order_of_an_unknown_kind_cannot_be_made() -> None:
    with pytest.raises(ValueError, match="unknown command kind 'dance'"):
        orders.order_of("dance")


@pytest.mark.parametrize("state", [State.TAKING_OFF, State.GOTO, State.SWARM, State.FAILSAFE])
def test_hold_from_every_airborne_state(state: State) -> None:
    life = at(state)
    d = life.request(Request(orders.Hold()))
    assert d.accepted and d.effects == (Hold(),) and life.state is State.HOLD


@pytest.mark.parametrize("state", [State.HOLD, State.GOTO, State.SWARM, State.FAILSAFE])
def test_abort_holds_then_lands(state: State) -> None:
    life = at(state)
    d = life.request(Request(orders.Abort()))
    assert d.effects == (Hold(), Land()) and life.state is State.LANDING


def test_land_while_landing_is_accepted_without_effect() -> None:
    life = at(State.LANDING)
    for order in (orders.Land(), orders.Abort()):
        d = life.request(Request(order))
        assert d.accepted and d.effects == () and life.state is State.LANDING


def test_swarm_on_twice_and_off_twice() -> None:
    life = at(State.SWARM)
    assert life.request(Request(orders.Swarm(True))).effects == ()
    d = life.request(Request(orders.Swarm(False)))
    assert d.effects == (SwarmOff(), Hold()) and life.state is State.HOLD
    d = life.request(Request(orders.Swarm(False)))
    assert d.accepted and d.effects == () and life.state is State.HOLD


def test_swarm_on_gives_no_target_and_target_here_holds_in_place() -> None:
    life = at(State.HOLD)
    assert life.request(Request(orders.Swarm(True))).effects == (SwarmOn(),)
    assert not life.has_target  # the start rule: a follower
    d = life.request(Request(orders.Target(here=True)))
    assert d.accepted and d.effects == (TargetHere(),) and life.has_target


def test_passive_commands_never_change_state() -> None:
    for state in State:
        life = at(state)
        assert life.request(Request(orders.Heartbeat())).accepted
        assert life.state is state
    assert at(State.IDLE).request(Request(HAND_OUT)).accepted


def test_an_unsafe_takeoff_is_refused_with_its_reason_and_stays_idle() -> None:
    life = at(State.IDLE)
    why = "takeoff refused: agent 2 is in the air 1.0 m from this spot (clearance 3 m)"
    decision = life.request(Request(orders.Takeoff(5.0), unsafe=why))
    assert not decision.accepted and decision.reason == why and decision.effects == ()
    assert life.state is State.IDLE
    assert life.request(Request(orders.Takeoff(5.0))).accepted  # once clear
    assert life.state is State.TAKING_OFF


def test_takeoff_failure_returns_to_idle() -> None:
    life = at(State.TAKING_OFF)
    assert life.on_takeoff_failed("arm refused").accepted
    assert life.state is State.IDLE and life.last_reason == "arm refused"
    assert not at(State.HOLD).on_takeoff_failed("x").accepted


def test_airborne_event_only_when_taking_off() -> None:
    assert not at(State.IDLE).on_airborne().accepted
    life = at(State.SWARM)
    assert not life.on_airborne().accepted and life.state is State.SWARM


def test_landed_event() -> None:
    assert not at(State.IDLE).on_landed().accepted
    assert not at(State.TAKING_OFF).on_landed().accepted  # still on the ground before lift-off
    for state in (State.HOLD, State.GOTO, State.SWARM, State.LANDING, State.FAILSAFE):
        life = at(state)
        assert life.on_landed().accepted and life.state is State.IDLE


@pytest.mark.parametrize("state", [State.GOTO, State.SWARM])
def test_safety_hold_from_commanded_states(state: State) -> None:
    life = at(state)
    d = life.on_safety_hold("outside geofence")
    assert d.accepted and d.effects == (Hold(),) and life.state is State.HOLD
    assert life.last_reason == "outside geofence"


@pytest.mark.parametrize("state", [State.IDLE, State.HOLD, State.LANDING, State.FAILSAFE])
def test_safety_hold_ignored_when_not_commanding(state: State) -> None:
    life = at(state)
    assert not life.on_safety_hold("x").accepted and life.state is state


def test_safety_land_from_any_airborne_state() -> None:
    for state in (State.TAKING_OFF, State.HOLD, State.GOTO, State.SWARM, State.FAILSAFE):
        life = at(state)
        d = life.on_safety_land("ground station silent")
        assert d.effects == (Land(),) and life.state is State.LANDING
    assert not at(State.IDLE).on_safety_land("x").accepted


def test_failsafe_stops_commanding_and_only_a_command_leaves_it() -> None:
    life = at(State.SWARM)
    d = life.on_failsafe("offboard lost")
    assert d.effects == (StopCommanding(),) and life.state is State.FAILSAFE
    assert not life.on_failsafe("again").accepted and life.state is State.FAILSAFE
    assert not life.on_airborne().accepted and life.state is State.FAILSAFE
    assert life.request(Request(orders.Swarm(True))).effects == (SwarmOn(),)
    for state in (State.IDLE, State.LANDING):
        assert not at(state).on_failsafe("x").accepted


def test_an_agent_started_with_its_vehicle_in_the_air_is_in_failsafe_and_can_land() -> None:
    from visswarm_fly.decisions.lifecycle import STARTED_AIRBORNE

    life = Lifecycle()
    d = life.on_started_airborne()
    assert d.accepted and d.effects == () and life.state is State.FAILSAFE
    assert life.reason == STARTED_AIRBORNE
    assert not life.on_started_airborne().accepted  # once
    assert life.request(Request(orders.Land())).accepted and life.state is State.LANDING
