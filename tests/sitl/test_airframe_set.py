"""Airframes flown as one set (one call of the vehicle model a step for the whole fleet)
fly exactly as each flies alone, to the bit."""

from __future__ import annotations

import math
import random

import pytest

from visswarm_fly.dynamics import Vehicles, WindConfig
from visswarm_fly.sitl.control import NAN, Setpoint
from visswarm_fly.sitl.flight import FlightModel
from visswarm_fly.sitl.modes import FlightMode
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.sitl.physics import Airframe, AirframeSet

DT = 0.01


def _fleet(n: int) -> list[FlightModel]:
    models = []
    for k in range(n):
        params = ParameterTable({"MPC_XY_VEL_MAX": 4.0 + k})  # limits of its own each
        model = FlightModel(params, lag_tau=0.1 if k % 2 == 0 else 0.0)
        assert model.arm(0.0) == 0
        assert model.takeoff(NAN, 0.0) == 0
        models.append(model)
    return models


def _state(model: FlightModel) -> tuple[object, ...]:
    body = model.body
    kinematics = (*body.position, *body.velocity, *body.thrust_accel, body.yaw)
    flags = (body.on_ground, body.last_impact_speed, model.mode, model.armed)
    return (*kinematics, *flags, sorted(model.events.items()))


def test_a_set_flies_each_airframe_exactly_as_alone() -> None:
    rng = random.Random(4)
    alone, together = _fleet(3), _fleet(3)
    airframes = AirframeSet([m.body for m in together])
    for step in range(3000):
        now = (step + 1) * DT
        if step % 150 == 0:  # new offboard setpoints, the same for both fleets
            for a, b in zip(alone, together, strict=True):
                accel = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-2, 2))
                setpoint = Setpoint(acceleration=accel, yaw_rate=0.3)
                for model in (a, b):
                    model.offboard_setpoint(setpoint, now)
                    if step == 600:
                        model.set_mode(FlightMode.OFFBOARD, now, 0.0)
                    if step == 2400:
                        model.land()
        for model in alone:
            model.step(now, DT)
        started = [model.start_step(now) for model in together]
        airframes.advance(DT)
        for model, start in zip(together, started, strict=True):
            model.end_step(now, DT, start)
    assert [repr(_state(m)) for m in alone] == [repr(_state(m)) for m in together]
    assert together[0].body.position != together[1].body.position


def test_a_member_s_own_step_moves_only_itself() -> None:
    bodies = [Airframe(), Airframe()]
    AirframeSet(bodies)
    before = bodies[1].position, bodies[1].velocity
    bodies[0].step(DT, (0.0, 0.0, -15.0), 0.0, FlightModel(ParameterTable()).limits(), True)
    assert bodies[0].position[2] < 0.0
    assert (bodies[1].position, bodies[1].velocity) == before


def test_gusts_are_not_joined() -> None:
    gusty = Airframe(wind=WindConfig(gust_std=0.3, seed=1))
    with pytest.raises(ValueError, match="gusts"):
        Vehicles.joined([gusty.model, Airframe().model])
    members = [Airframe(), Airframe()]
    AirframeSet(members)
    with pytest.raises(ValueError, match="gusts"):
        members[0].set_wind(WindConfig(gust_std=0.3, seed=1))
    members[0].set_wind(WindConfig(steady=(0.5, 0.0, 0.0)))  # a steady wind is its own
    assert math.isfinite(members[0].position[0])
