"""The pure fault decisions with injected times: autopilot link, resume, duplicate id."""

from __future__ import annotations

import numpy as np
import pytest

from visswarm_fly import orders
from visswarm_fly.decisions.autopilot_link import AutopilotLink, LinkChange
from visswarm_fly.decisions.lifecycle import (
    LINK_BACK_AIRBORNE,
    LINK_BACK_GROUND,
    LINK_BACK_LANDING,
    LINK_LOST,
    Hold,
    Land,
    Lifecycle,
    Request,
    State,
    StopCommanding,
    SwarmOn,
)
from visswarm_fly.decisions.safety import RESUME_LINK_DOWN, RESUME_ON_GROUND, resume_blocker
from visswarm_fly.mission.schema import BoxFence, FlightConfig

# ---------------------------------------------------------------- autopilot link


def test_link_lost_after_the_timeout_back_after_the_settle_time() -> None:
    link = AutopilotLink(timeout=1.0, settle=1.0)
    assert link.update(10.0, True, 9.5) is None and link.up
    assert link.update(10.4, True, 9.5) is None  # 0.9 s old: still up
    assert link.update(10.6, True, 9.5) is LinkChange.LOST and not link.up
    assert link.update(11.0, True, 9.5) is None  # nothing new: stays down
    assert link.update(12.0, True, 12.0) is None  # alive again, settling
    assert link.update(12.5, False, 12.5) is None  # a break: the settle time starts again
    assert link.update(13.0, True, 13.0) is None
    assert link.update(13.9, True, 13.9) is None
    assert link.update(14.0, True, 14.0) is LinkChange.REGAINED and link.up
    assert link.losses == 1


def test_disconnected_is_lost_whatever_the_stamps() -> None:
    link = AutopilotLink()
    assert link.update(5.0, False, 5.0) is LinkChange.LOST
    assert link.update(5.0, True, None) is None


# ---------------------------------------------------------------- lifecycle: link


@pytest.mark.parametrize("state", [State.TAKING_OFF, State.HOLD, State.GOTO, State.SWARM])
def test_link_lost_in_the_air_is_failsafe(state: State) -> None:
    life = Lifecycle(state)
    d = life.on_link_lost()
    assert d.accepted and d.effects == (StopCommanding(),)
    assert life.state is State.FAILSAFE and life.reason == LINK_LOST


@pytest.mark.parametrize("state", [State.IDLE, State.LANDING, State.FAILSAFE])
def test_link_lost_elsewhere_keeps_the_state_and_says_why(state: State) -> None:
    life = Lifecycle(state)
    assert not life.on_link_lost().accepted
    assert life.state is state and life.reason == LINK_LOST


def test_every_command_is_refused_while_the_link_is_down() -> None:
    life = Lifecycle(State.SWARM)
    life.on_link_lost()
    for req in (Request(orders.Land()), Request(orders.Hold()), Request(orders.Resume()),
                Request(orders.Abort()), Request(orders.Swarm(True))):
        d = life.request(req)
        assert not d.accepted and LINK_LOST in d.reason
    assert life.request(Request(orders.Heartbeat())).accepted
    assert life.state is State.FAILSAFE


def test_link_back_airborne_holds_and_accepts_commands() -> None:
    life = Lifecycle(State.SWARM)
    life.on_link_lost()
    d = life.on_link_regained(in_air=True)
    assert d.accepted and d.effects == (Hold(),)
    assert life.state is State.HOLD and life.reason == LINK_BACK_AIRBORNE
    assert life.request(Request(orders.Swarm(True))).accepted and life.state is State.SWARM
    assert life.reason == ""  # a command put it there


def test_link_back_on_the_ground_is_idle_and_can_take_off() -> None:
    life = Lifecycle(State.SWARM)
    life.on_link_lost()
    d = life.on_link_regained(in_air=False)
    assert d.accepted and life.state is State.IDLE and life.reason == LINK_BACK_GROUND
    assert life.request(Request(orders.Takeoff(5.0))).accepted


def test_link_back_while_landing_lands_again() -> None:
    life = Lifecycle(State.LANDING)
    life.on_link_lost()
    d = life.on_link_regained(in_air=True)
    assert d.effects == (Land(),) and life.state is State.LANDING
    assert life.reason == LINK_BACK_LANDING


# ---------------------------------------------------------------- lifecycle: resume


@pytest.mark.parametrize("state", [State.FAILSAFE, State.HOLD])
def test_resume_from_failsafe_or_hold_re_enters_the_swarm_keeping_the_role(state: State) -> None:
    life = Lifecycle(state)
    life.last_reason = "control loop stalled 3.10 s: watchdog braked and held"
    d = life.request(Request(orders.Resume()))
    assert d.accepted and d.effects == (SwarmOn(resume=True),)
    assert life.state is State.SWARM and life.reason == ""


@pytest.mark.parametrize(
    "state", [State.IDLE, State.TAKING_OFF, State.GOTO, State.SWARM, State.LANDING]
)
def test_resume_elsewhere_is_refused_with_the_state(state: State) -> None:
    life = Lifecycle(state)
    d = life.request(Request(orders.Resume()))
    assert not d.accepted and d.reason == f"resume only from failsafe or hold, state is {state}"
    assert life.state is state


def test_resume_refused_with_the_reason_it_is_unsafe() -> None:
    life = Lifecycle(State.FAILSAFE)
    d = life.request(Request(orders.Resume(), unsafe="own position stale: 2.00 s old"))
    assert not d.accepted and d.reason == "own position stale: 2.00 s old"
    assert life.state is State.FAILSAFE


FLIGHT = FlightConfig(
    pose_timeout=0.5, ground_hold_after=3.0, ground_land_after=10.0,
    geofence=BoxFence(min=(-50.0, -50.0, 0.0), max=(50.0, 50.0, 30.0)),
)
HERE = np.array([1.0, 2.0, 10.0])


@pytest.mark.parametrize(
    ("facts", "reason"),
    [
        ({}, ""),
        ({"link_up": False}, RESUME_LINK_DOWN),
        ({"in_air": False}, RESUME_ON_GROUND),
        ({"position": None}, "own position invalid: no position"),
        ({"position": np.array([np.nan, 0.0, 10.0])}, "own position invalid: not finite"),
        ({"position_stamp": 98.0}, "own position stale: 2.00 s old"),
        ({"position": np.array([60.0, 0.0, 10.0])}, "outside geofence at (60.0, 0.0, 10.0)"),
        ({"ground_last_heard": 95.0}, "ground station silent for 5.0 s"),
    ],
)
def test_resume_blocker(facts: dict[str, object], reason: str) -> None:
    given: dict[str, object] = {
        "now": 100.0, "link_up": True, "in_air": True, "position_stamp": 99.9,
        "position": HERE, "ground_last_heard": 99.0, "flight": FLIGHT, **facts,
    }
    assert resume_blocker(**given) == reason  # type: ignore[arg-type]


# ---------------------------------------------------------------- lifecycle: duplicate id

DUP = "another process flies with id 1"


@pytest.mark.parametrize("state", [State.TAKING_OFF, State.GOTO, State.SWARM])
def test_duplicate_id_while_commanding_holds(state: State) -> None:
    life = Lifecycle(state)
    d = life.on_duplicate_id(DUP)
    assert d.accepted and d.effects == (Hold(),) and life.state is State.HOLD
    assert life.reason == DUP and not life.may_exit(armed=True)


def test_duplicate_id_while_landing_keeps_landing_and_exits_only_landed_and_disarmed() -> None:
    life = Lifecycle(State.LANDING)
    d = life.on_duplicate_id(DUP)
    assert not d.accepted and life.state is State.LANDING and life.reason == DUP
    assert not life.may_exit(armed=True) and not life.may_exit(armed=False)
    assert life.on_landed().accepted
    assert not life.may_exit(armed=True)  # touched down, not yet disarmed
    assert life.may_exit(armed=False)


def test_duplicate_id_refuses_what_starts_flying_allows_landing() -> None:
    life = Lifecycle(State.HOLD)
    life.on_duplicate_id(DUP)
    for req in (Request(orders.Resume()), Request(orders.Swarm(True)),
                Request(orders.Goto((0, 0, 5)))):
        d = life.request(req)
        assert not d.accepted and DUP in d.reason
    assert life.request(Request(orders.Land())).accepted and life.state is State.LANDING
