"""The stub's pure parts in simulated time: physics, modes, params, setpoints, failsafes."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.sitl.control import Setpoint
from visswarm_fly.sitl.flight import ACCEPTED, TEMPORARILY_REJECTED, FlightModel
from visswarm_fly.sitl.geodesy import GeoPoint, geodetic_to_ned, ned_to_geodetic
from visswarm_fly.sitl.modes import (
    FlightMode,
    MainMode,
    decode_custom_mode,
    encode_custom_mode,
    flight_mode_from_request,
)
from visswarm_fly.sitl.params import INT32, ParameterTable
from visswarm_fly.sitl.physics import Airframe, Limits, WindConfig, wrap_pi
from visswarm_fly.sitl.setpoints import SetpointRejected, decode_setpoint

DT = 0.01
WIDE = Limits(20.0, 5.0, 5.0, 10.0, 10.0, 10.0)
ORIGIN = GeoPoint(50.0764, 14.4180, 300.0)


def fly(model: FlightModel, seconds: float, start: float = 0.0) -> float:
    """Step the model for `seconds` of simulated time; return the end time."""
    now = start
    for _ in range(round(seconds / DT)):
        now += DT
        model.step(now, DT)
    return now


def test_px4_custom_mode_values() -> None:
    assert FlightMode.OFFBOARD.custom_mode == 6 << 16
    assert FlightMode.POSCTL.custom_mode == 3 << 16
    assert FlightMode.TAKEOFF.custom_mode == 4 << 16 | 2 << 24
    assert FlightMode.LOITER.custom_mode == 4 << 16 | 3 << 24
    assert FlightMode.RTL.custom_mode == 4 << 16 | 5 << 24
    assert FlightMode.LAND.custom_mode == 4 << 16 | 6 << 24
    for mode in FlightMode:
        assert decode_custom_mode(mode.custom_mode) == (mode.main, mode.sub)
        assert flight_mode_from_request(mode.main, mode.sub) is mode
    assert flight_mode_from_request(MainMode.MANUAL, 0) is None


@given(st.integers(0, 255), st.integers(0, 255))
def test_custom_mode_round_trip(main: int, sub: int) -> None:
    assert decode_custom_mode(encode_custom_mode(main, sub)) == (main, sub)


def test_param_table_defaults_ranges_and_bytewise_ints() -> None:
    table = ParameterTable()
    assert table["MIS_TAKEOFF_ALT"] == 2.5
    assert table["COM_OF_LOSS_T"] == 1.0
    assert table["COM_DISARM_LAND"] == 2.0
    assert table["COM_DISARM_PRFLT"] == 10.0
    for name in ("COM_OBL_RC_ACT", "MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN",
                 "MPC_ACC_HOR_MAX", "MPC_ACC_UP_MAX", "MPC_ACC_DOWN_MAX"):
        assert name in table
    assert not table.set("MIS_TAKEOFF_ALT", float("nan"))
    assert not table.set("MIS_TAKEOFF_ALT", 1000.0)
    assert not table.set("NOT_A_PARAM", 1.0)
    assert table["MIS_TAKEOFF_ALT"] == 2.5
    assert table.set("COM_OBL_RC_ACT", 4.0)
    wire = table.encode("COM_OBL_RC_ACT")
    assert struct.unpack("<i", struct.pack("<f", wire))[0] == 4
    assert table.decode("COM_OBL_RC_ACT", wire, INT32) == 4.0


@given(st.floats(-500, 500), st.floats(-500, 500), st.floats(-100, 100))
def test_geodesy_round_trip(north: float, east: float, down: float) -> None:
    point = ned_to_geodetic(ORIGIN, north, east, down)
    back = geodetic_to_ned(ORIGIN, point)
    assert back == pytest.approx((north, east, down), abs=1e-6)


def test_six_metres_east_is_six_metres() -> None:
    point = ned_to_geodetic(ORIGIN, 0.0, 6.0, 0.0)
    assert point.lat == pytest.approx(ORIGIN.lat, abs=1e-9)
    east_m = math.radians(point.lon - ORIGIN.lon) * 6_371_000 * math.cos(math.radians(ORIGIN.lat))
    assert east_m == pytest.approx(6.0, abs=1e-4)


def test_lagged_double_integrator_matches_analytic_solution() -> None:
    tau, t_end = 0.1, 2.0
    body = Airframe(lag_tau=tau)
    body.position = [0.0, 0.0, -10.0]
    body.on_ground = False
    for _ in range(round(t_end / DT)):
        body.step(DT, (1.0, 0.0, 0.0), 0.0, WIDE, thrust=True)
    v_expected = t_end - tau * (1.0 - math.exp(-t_end / tau))
    x_expected = t_end**2 / 2 - tau * t_end + tau**2 * (1.0 - math.exp(-t_end / tau))
    assert body.velocity[0] == pytest.approx(v_expected, abs=0.02)
    assert body.position[0] == pytest.approx(x_expected, abs=0.03)
    assert body.thrust_accel[0] == pytest.approx(1.0, abs=1e-6)
    roll, pitch = body.tilt()
    assert pitch == pytest.approx(-math.atan2(1.0, 9.80665), abs=1e-6)  # nose down to go north
    assert roll == pytest.approx(0.0, abs=1e-9)


def test_limits_ground_and_free_fall() -> None:
    tight = Limits(2.0, 1.0, 1.0, 3.0, 2.0, 2.0)
    body = Airframe(lag_tau=0.0)
    body.position = [0.0, 0.0, -50.0]
    body.on_ground = False
    for _ in range(500):
        body.step(DT, (100.0, 0.0, -100.0), 0.0, tight, thrust=True)
    assert math.hypot(body.velocity[0], body.velocity[1]) == pytest.approx(2.0)
    assert body.velocity[2] == pytest.approx(-1.0)
    assert body.thrust_accel[0] == pytest.approx(3.0)
    for _ in range(1000):  # disarmed: gravity only, down to the ground, then at rest
        body.step(DT, (0.0, 0.0, 0.0), 0.0, tight, thrust=False)
    assert body.position[2] == 0.0 and body.on_ground
    assert body.velocity == [0.0, 0.0, 0.0]
    assert body.last_impact_speed > 10.0


def test_wind_gusts_are_seeded_and_push_the_vehicle() -> None:
    def drift(seed: int) -> float:
        body = Airframe(wind=WindConfig(steady=(0.5, 0.0, 0.0), gust_std=0.3, seed=seed))
        body.position = [0.0, 0.0, -10.0]
        body.on_ground = False
        for _ in range(200):
            body.step(DT, (0.0, 0.0, 0.0), 0.0, WIDE, thrust=True)
        return body.position[1]

    assert drift(1) == drift(1)
    assert drift(1) != drift(2)


def test_wrap_pi() -> None:
    assert wrap_pi(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_pi(-math.pi / 2) == pytest.approx(-math.pi / 2)


def _target(mask: int, frame: int = mavlink.MAV_FRAME_LOCAL_NED, **fields: float):
    values = {"x": 0.0, "y": 0.0, "z": 0.0, "vx": 0.0, "vy": 0.0, "vz": 0.0, "afx": 0.0,
              "afy": 0.0, "afz": 0.0, "yaw": 0.0, "yaw_rate": 0.0, **fields}
    return mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, values["x"], values["y"], values["z"], values["vx"], values["vy"],
        values["vz"], values["afx"], values["afy"], values["afz"], values["yaw"],
        values["yaw_rate"])


ACCEL_YAWRATE = 0b0000_0100_0011_1111  # ignore position, velocity, yaw: accel + yaw rate
VELOCITY_ONLY = 0b0000_1101_1100_0111


def test_setpoint_masks_frames_and_rejections() -> None:
    sp = decode_setpoint(_target(ACCEL_YAWRATE, afx=1.0, yaw_rate=0.3, x=float("nan")),
                         (0.0, 0.0, -5.0), 0.0)
    assert sp.acceleration == (1.0, 0.0, 0.0) and sp.yaw_rate == 0.3
    assert all(math.isnan(v) for v in (*sp.position, *sp.velocity, sp.yaw))
    body = decode_setpoint(_target(VELOCITY_ONLY, frame=mavlink.MAV_FRAME_BODY_NED, vx=1.0,
                                   afy=float("inf")), (0.0, 0.0, 0.0), math.pi / 2)
    assert body.velocity[1] == pytest.approx(1.0) and body.velocity[0] == pytest.approx(0.0)
    with pytest.raises(SetpointRejected, match="force"):
        decode_setpoint(_target(ACCEL_YAWRATE | 512, afx=1.0), (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(SetpointRejected, match="non_finite"):
        decode_setpoint(_target(ACCEL_YAWRATE, afx=float("nan")), (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(SetpointRejected, match="empty"):
        decode_setpoint(_target(0b1111_1111_1111), (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(SetpointRejected, match="frame"):
        decode_setpoint(_target(VELOCITY_ONLY, frame=mavlink.MAV_FRAME_GLOBAL_INT),
                        (0.0, 0.0, 0.0), 0.0)


def test_takeoff_loiter_land_and_auto_disarm_after_landing() -> None:
    model = FlightModel(ParameterTable())
    assert model.takeoff(float("nan"), 300.0) == TEMPORARILY_REJECTED  # disarmed
    assert model.arm(0.0) == ACCEPTED and model.armed
    assert model.takeoff(float("nan"), 300.0) == ACCEPTED
    assert model.landed_state() == mavlink.MAV_LANDED_STATE_ON_GROUND
    now = fly(model, 6.0)
    assert model.mode is FlightMode.LOITER
    assert model.body.position[2] == pytest.approx(-2.5, abs=0.2)
    assert model.landed_state() == mavlink.MAV_LANDED_STATE_IN_AIR
    assert model.disarm(force=False) == TEMPORARILY_REJECTED and model.armed
    model.land()
    while not model.on_ground:
        now = fly(model, DT, now)
    assert model.landed_state() == mavlink.MAV_LANDED_STATE_ON_GROUND
    now = fly(model, 1.8, now)
    assert model.armed  # COM_DISARM_LAND = 2 s after touchdown
    now = fly(model, 0.4, now)
    assert not model.armed
    assert model.events.get("auto_disarm_land") == 1


def test_auto_disarm_without_takeoff_uses_com_disarm_prflt() -> None:
    params = ParameterTable({"COM_DISARM_PRFLT": 3.0})
    model = FlightModel(params)
    model.arm(0.0)
    now = fly(model, 2.8)
    assert model.armed
    fly(model, 0.4, now)
    assert not model.armed and model.events == {"auto_disarm_preflight": 1}


@pytest.mark.parametrize(("action", "mode"), [(0, FlightMode.POSCTL), (3, FlightMode.RTL),
                                              (4, FlightMode.LAND), (5, FlightMode.LOITER)])
def test_offboard_loss_follows_com_obl_rc_act(action: int, mode: FlightMode) -> None:
    model = FlightModel(ParameterTable({"COM_OBL_RC_ACT": action, "COM_OF_LOSS_T": 0.5}))
    model.set_state((0.0, 0.0, -10.0))
    model.arm(0.0)
    assert model.set_mode(FlightMode.OFFBOARD, 0.0, 300.0) == TEMPORARILY_REJECTED
    hover = Setpoint(velocity=(1.0, 0.0, 0.0))
    model.offboard_setpoint(hover, 0.0)
    assert model.set_mode(FlightMode.OFFBOARD, 0.0, 300.0) == ACCEPTED
    now = 0.0
    for _ in range(100):  # 1 s of streaming at 100 Hz keeps offboard
        now += DT
        model.offboard_setpoint(hover, now)
        model.step(now, DT)
    assert model.mode is FlightMode.OFFBOARD and model.body.velocity[0] > 0.5
    now = fly(model, 0.45, now)
    assert model.mode is FlightMode.OFFBOARD
    fly(model, 0.1, now)
    assert model.mode is mode and model.events["offboard_lost"] == 1


def test_hold_keeps_position_against_wind() -> None:
    model = FlightModel(ParameterTable(), wind=WindConfig(steady=(0.5, -0.3, 0.0)))
    model.set_state((0.0, 0.0, -10.0))
    model.arm(0.0)
    fly(model, 20.0)
    assert model.mode is FlightMode.LOITER
    assert math.hypot(model.body.position[0], model.body.position[1]) < 1.0


def test_rtl_climbs_returns_and_lands_at_home() -> None:
    model = FlightModel(ParameterTable({"RTL_RETURN_ALT": 15.0, "MPC_Z_VEL_MAX_DN": 3.0}))
    model.set_state((30.0, -20.0, -5.0))
    model.arm(0.0)
    assert model.return_to_launch() == ACCEPTED
    now, peak = 0.0, 0.0
    for _ in range(60):
        now = fly(model, 1.0, now)
        peak = max(peak, -model.body.position[2])
        if not model.armed:
            break
    assert peak == pytest.approx(15.0, abs=0.5)
    assert model.on_ground and not model.armed
    assert math.hypot(model.body.position[0], model.body.position[1]) < 0.6


def test_battery_drains_with_armed_time_only() -> None:
    model = FlightModel(ParameterTable({"COM_DISARM_PRFLT": -1.0}))
    fly(model, 5.0)
    assert model.battery_remaining == 1.0
    model.arm(5.0)
    fly(model, 60.0, 5.0)
    assert model.battery_remaining == pytest.approx(1.0 - 60.0 / 1200.0, abs=1e-6)
    assert model.armable
    model.armed_seconds = 1190.0
    model.disarm(force=True)
    assert not model.armable and model.arm(0.0) == TEMPORARILY_REJECTED


def test_forced_disarm_in_the_air_falls_and_counts_a_hard_landing() -> None:
    model = FlightModel(ParameterTable())
    model.set_state((0.0, 0.0, -8.0))
    model.arm(0.0)
    now = fly(model, 0.5)
    assert model.disarm(force=False) == TEMPORARILY_REJECTED
    assert model.disarm(force=True) == ACCEPTED and not model.armed
    fly(model, 2.0, now)
    assert model.on_ground and model.events["hard_landing"] == 1
    assert model.body.last_impact_speed == pytest.approx(math.sqrt(2 * 9.80665 * 8.0), rel=0.05)
