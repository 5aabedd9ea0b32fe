# Over 400 lines: every protocol case shares one fleet, which is costly to start.
"""The stub against pymavlink: heartbeat modes, parameters, commands, intervals,
failsafes, addressing, garbage and tlogs. One shared fleet; each test owns a vehicle."""

from __future__ import annotations

import math
import random
import socket
import struct
import time
from collections.abc import Iterator

import pytest
from pymavlink import mavutil

from tests.sitl.helpers import MavClient, free_base_port
from visswarm_fly.sitl import Fleet, FlightMode, ned_to_geodetic

pytestmark = pytest.mark.integration
mav = mavutil.mavlink
NAN = float("nan")
ACCEL_ONLY = 0b0000_1100_0011_1111  # accelerations used; position, velocity, yaw ignored


@pytest.fixture(scope="module")
def fleet() -> Iterator[Fleet]:
    with Fleet(count=7, base_port=free_base_port(7)) as running:
        yield running


def agent_side(fleet: Fleet, index: int) -> MavClient:
    """A client where vehicle `index` sends its stream (like the onboard agent)."""
    client = MavClient(f"udpin:127.0.0.1:{fleet.config.base_port + index}")
    assert client.heartbeat(index + 1) is not None
    return client


def request_heartbeat(client: MavClient, sysid: int):
    ack = client.command(sysid, mav.MAV_CMD_REQUEST_MESSAGE, 0.0)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    return client.heartbeat(sysid, timeout=1.0)


def send_accel(client: MavClient, sysid: int, north: float = 0.0, mask: int = ACCEL_ONLY,
               frame: int = mav.MAV_FRAME_LOCAL_NED) -> None:
    client.conn.mav.set_position_target_local_ned_send(
        0, sysid, 1, frame, mask, 0, 0, 0, 0, 0, 0, north, 0.0, 0.0, 0, 0)


def test_heartbeat_decodes_every_mode(fleet: Fleet) -> None:
    client = agent_side(fleet, 0)
    try:
        hb = client.heartbeat(1)
        assert (hb.type, hb.autopilot) == (mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4)
        assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.system_status == mav.MAV_STATE_STANDBY
        assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "LOITER"
        client.set_param(1, "RTL_RETURN_ALT", 4.0)
        assert client.command(1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == 0
        assert client.command(1, mav.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7).result == 0
        hb = request_heartbeat(client, 1)
        assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.system_status == mav.MAV_STATE_ACTIVE
        assert mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode) == "TAKEOFF"
        assert client.wait("EXTENDED_SYS_STATE", 2.0,
                           lambda m: m.landed_state == mav.MAV_LANDED_STATE_TAKEOFF)
        assert client.wait("HEARTBEAT", 8.0, lambda m: m.custom_mode == (4 << 16 | 3 << 24))
        seen = {}
        for name, main, sub in [("POSCTL", 3, 0), ("LOITER", 4, 3), ("OFFBOARD", 6, 0),
                                ("RTL", 4, 5), ("LAND", 4, 6)]:
            if name == "OFFBOARD":
                send_accel(client, 1)
                time.sleep(0.05)
            ack = client.set_mode(1, main, sub)
            assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, name
            if name == "OFFBOARD":  # a fresh setpoint: offboard holds COM_OF_LOSS_T (1 s) more
                send_accel(client, 1)
            hb = request_heartbeat(client, 1)
            seen[name] = mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode)
            assert (hb.custom_mode >> 16 & 0xFF, hb.custom_mode >> 24) == (main, sub)
        assert seen == {"POSCTL": "POSCTL", "LOITER": "LOITER", "OFFBOARD": "OFFBOARD",
                        "RTL": "RTL", "LAND": "LAND"}
        assert fleet.vehicles[0].state.mode is FlightMode.LAND
        manual = client.set_mode(1, 1, 0)  # MANUAL needs an RC the stub does not have
        assert manual.result == mav.MAV_RESULT_TEMPORARILY_REJECTED
        assert client.set_mode(1, 77, 0).result == mav.MAV_RESULT_DENIED
    finally:
        client.close()


def test_parameters_list_read_write(fleet: Fleet) -> None:
    client = agent_side(fleet, 1)
    try:
        client.conn.mav.param_request_list_send(2, 1)
        values = {}
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            msg = client.wait("PARAM_VALUE", 0.5)
            if msg is None:
                break
            values[msg.param_id] = msg
            if len(values) == msg.param_count:
                break
        assert len(values) == values["MIS_TAKEOFF_ALT"].param_count >= 12
        assert values["MIS_TAKEOFF_ALT"].param_value == pytest.approx(2.5)
        assert values["COM_OF_LOSS_T"].param_value == pytest.approx(1.0)
        assert values["COM_DISARM_PRFLT"].param_value == pytest.approx(10.0)
        rc_act = values["COM_OBL_RC_ACT"]
        assert rc_act.param_type == mav.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", rc_act.param_value))[0] == 0
        assert client.set_param(2, "MIS_TAKEOFF_ALT", 4.0).param_value == pytest.approx(4.0)
        assert client.read_param(2, "MIS_TAKEOFF_ALT").param_value == pytest.approx(4.0)
        assert fleet.vehicles[1].params["MIS_TAKEOFF_ALT"] == 4.0
        bytewise_3 = struct.unpack("<f", struct.pack("<i", 3))[0]
        echoed = client.set_param(2, "COM_OBL_RC_ACT", bytewise_3, mav.MAV_PARAM_TYPE_INT32)
        assert struct.unpack("<i", struct.pack("<f", echoed.param_value))[0] == 3
        rejected = client.set_param(2, "MPC_XY_VEL_MAX", NAN)  # answered with the old value
        assert rejected.param_value == pytest.approx(12.0)
        by_index = client.conn.mav.param_request_read_send(2, 1, b"", 0)
        assert by_index is None and client.wait("PARAM_VALUE", 2.0).param_index == 0
        # The takeoff altitude really comes from the table.
        client.command(2, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        client.command(2, mav.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7)
        assert client.wait("HEARTBEAT", 8.0, lambda m: m.custom_mode == (4 << 16 | 3 << 24))
        assert fleet.vehicles[1].state.position[2] == pytest.approx(-4.0, abs=0.3)
        client.command(2, mav.MAV_CMD_NAV_LAND)
    finally:
        client.close()


def test_command_acks_repeats_intervals_and_requests(fleet: Fleet) -> None:
    client = agent_side(fleet, 2)
    vehicle = fleet.vehicles[2]
    try:
        assert client.command(3, 31337).result == mav.MAV_RESULT_UNSUPPORTED
        assert client.command(3, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.5).result == (
            mav.MAV_RESULT_DENIED)
        before = vehicle.commands.handled.get(mav.MAV_CMD_DO_SET_MODE, 0)
        first = client.command(3, mav.MAV_CMD_DO_SET_MODE, 1.0, 3.0, 0.0, confirmation=0)
        again = client.command(3, mav.MAV_CMD_DO_SET_MODE, 1.0, 3.0, 0.0, confirmation=1)
        assert first.result == again.result == mav.MAV_RESULT_ACCEPTED
        assert vehicle.commands.handled[mav.MAV_CMD_DO_SET_MODE] == before + 1
        assert vehicle.state.stats["command_repeats"] >= 1
        # Message intervals: 10 Hz, off, back to the default 30 Hz.
        lpn = float(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
        assert client.command(3, mav.MAV_CMD_SET_MESSAGE_INTERVAL, lpn, 100_000.0).result == 0
        client.drain()
        assert 7 <= client.count("LOCAL_POSITION_NED", 1.0, 3) <= 13
        client.command(3, mav.MAV_CMD_GET_MESSAGE_INTERVAL, lpn)
        assert client.wait("MESSAGE_INTERVAL", 1.0).interval_us == 100_000
        assert client.command(3, mav.MAV_CMD_SET_MESSAGE_INTERVAL, lpn, -1.0).result == 0
        client.drain()
        assert client.count("LOCAL_POSITION_NED", 0.5, 3) == 0
        assert client.command(3, mav.MAV_CMD_SET_MESSAGE_INTERVAL, lpn, 0.0).result == 0
        client.drain()
        assert 25 <= client.count("LOCAL_POSITION_NED", 1.0, 3) <= 35
        bad = client.command(3, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999.0, 1e5)
        assert bad.result == mav.MAV_RESULT_DENIED
        # Request message: AUTOPILOT_VERSION with a uid of its own; HOME_POSITION.
        ack = client.command(3, mav.MAV_CMD_REQUEST_MESSAGE,
                             float(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
        assert ack.result == mav.MAV_RESULT_ACCEPTED
        version = client.wait("AUTOPILOT_VERSION", 1.0)
        assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert version.uid != fleet.vehicles[3].uid and version.uid == vehicle.uid
        client.command(3, mav.MAV_CMD_REQUEST_MESSAGE, float(mav.MAVLINK_MSG_ID_HOME_POSITION))
        home = client.wait("HOME_POSITION", 1.0)
        assert home.latitude == round(vehicle.home.lat * 1e7)
        assert home.longitude == round(vehicle.home.lon * 1e7)
        assert client.command(3, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0).result == 0
        assert client.wait("AUTOPILOT_VERSION", 1.0) is not None
        # COMMAND_INT carries commands too.
        client.conn.mav.command_int_send(3, 1, 0, mav.MAV_CMD_DO_SET_MODE, 0, 0, 1.0, 4.0, 3.0,
                                         0, 0, 0, 0)
        ack = client.wait("COMMAND_ACK", 2.0, lambda m: m.command == mav.MAV_CMD_DO_SET_MODE)
        assert ack.result == mav.MAV_RESULT_ACCEPTED and vehicle.state.mode is FlightMode.LOITER
    finally:
        client.close()


def test_gps_matches_local_position_and_homes_are_a_row(fleet: Fleet) -> None:
    client = agent_side(fleet, 3)
    try:
        gps = client.wait("GPS_RAW_INT", 1.0)
        assert gps.fix_type == mav.GPS_FIX_TYPE_RTK_FIXED
        home = client.wait("HOME_POSITION", 3.0)
        assert home.latitude == round(50.0764e7)
        east = math.radians((home.longitude - 14.4180e7) * 1e-7) * 6_371_000 * math.cos(
            math.radians(50.0764))
        assert east == pytest.approx(3 * 6.0, abs=0.02)  # vehicle index 3, 6 m apart
        pos = client.wait("GLOBAL_POSITION_INT", 1.0)
        assert pos.alt == 300_000 and pos.relative_alt == 0
        sys_status = client.wait("SYS_STATUS", 1.0)
        needed = mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_PREARM_CHECK
        assert sys_status.onboard_control_sensors_health & needed == needed
        battery = client.wait("BATTERY_STATUS", 3.0)
        assert 90 <= battery.battery_remaining <= 100
    finally:
        client.close()


def test_offboard_loss_falls_back_to_position_hold(fleet: Fleet) -> None:
    client = agent_side(fleet, 4)
    try:
        client.set_param(5, "COM_OF_LOSS_T", 0.5)
        assert client.set_mode(5, 6, 0).result == mav.MAV_RESULT_TEMPORARILY_REJECTED
        assert client.command(5, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == 0
        for _ in range(3):
            send_accel(client, 5, 0.0, mask=ACCEL_ONLY | 512)  # FORCE: rejected, not a setpoint
        time.sleep(0.05)
        assert client.set_mode(5, 6, 0).result == mav.MAV_RESULT_TEMPORARILY_REJECTED
        assert fleet.vehicles[4].state.stats["setpoint_force"] == 3
        send_accel(client, 5)
        assert client.set_mode(5, 6, 0).result == mav.MAV_RESULT_ACCEPTED
        lift = 0b0000_1100_0011_1111
        for _ in range(20):  # 1 s climbing on acceleration setpoints
            client.conn.mav.set_position_target_local_ned_send(
                0, 5, 1, mav.MAV_FRAME_LOCAL_NED, lift, 0, 0, 0, 0, 0, 0, 0.0, 0.0, -1.5, 0, 0)
            time.sleep(0.05)
        state = fleet.vehicles[4].state
        assert state.mode is FlightMode.OFFBOARD and not state.landed
        stopped = time.monotonic()
        hb = client.wait("HEARTBEAT", 3.0, lambda m: m.custom_mode == 3 << 16)
        assert hb is not None and time.monotonic() - stopped < 2.5  # 0.5 s + <= 1 s heartbeat
        state = fleet.vehicles[4].state
        assert state.mode is FlightMode.POSCTL and state.events["offboard_lost"] == 1
        assert state.armed and not state.landed
        lost_at = -state.position[2]
        time.sleep(2.5)  # it was climbing at ~1.5 m/s: it brakes, then holds
        settled = fleet.vehicles[4].state
        time.sleep(0.5)
        held = fleet.vehicles[4].state
        assert math.hypot(*held.velocity) < 0.2
        assert -held.position[2] == pytest.approx(-settled.position[2], abs=0.1)
        assert -held.position[2] == pytest.approx(lost_at, abs=1.0)
        assert held.mode is FlightMode.POSCTL
        client.command(5, mav.MAV_CMD_NAV_LAND)
    finally:
        client.close()


def test_auto_disarm_and_disarm_refused_in_air(fleet: Fleet) -> None:
    client = agent_side(fleet, 5)
    try:
        client.set_param(6, "COM_DISARM_PRFLT", 1.0)
        client.set_param(6, "COM_DISARM_LAND", 0.5)
        client.set_param(6, "MIS_TAKEOFF_ALT", 1.0)  # a short hop keeps the test quick
        client.set_param(6, "MPC_LAND_SPEED", 1.0)
        assert client.command(6, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == 0
        assert client.wait("HEARTBEAT", 3.0,
                           lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        assert fleet.vehicles[5].state.events["auto_disarm_preflight"] == 1
        client.command(6, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        client.command(6, mav.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7)
        assert client.wait("EXTENDED_SYS_STATE", 3.0,
                           lambda m: m.landed_state == mav.MAV_LANDED_STATE_IN_AIR)
        refused = client.command(6, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        assert refused.result == mav.MAV_RESULT_TEMPORARILY_REJECTED
        assert fleet.vehicles[5].state.armed
        assert client.command(6, mav.MAV_CMD_NAV_LAND).result == 0
        assert client.wait("EXTENDED_SYS_STATE", 8.0,
                           lambda m: m.landed_state == mav.MAV_LANDED_STATE_ON_GROUND)
        assert client.wait("HEARTBEAT", 3.0,
                           lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        assert fleet.vehicles[5].state.events["auto_disarm_land"] == 1
    finally:
        client.close()


def test_wrong_system_ignored_and_gcs_port_answers(fleet: Fleet) -> None:
    vehicle = fleet.vehicles[0]
    gcs = MavClient(f"udpout:127.0.0.1:{fleet.config.listen_port(0)}")
    try:
        gcs.conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert gcs.heartbeat(1) is not None  # the vehicle now answers this peer too
        before = vehicle.state.stats.get("not_for_me", 0)
        assert gcs.command(2, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, timeout=0.7) is None
        assert gcs.command(1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, component=55,
                           timeout=0.7) is None
        gcs.conn.mav.param_set_send(9, 1, b"MIS_TAKEOFF_ALT", 9.0, 9)
        assert gcs.wait("PARAM_VALUE", 0.5) is None
        assert vehicle.state.stats["not_for_me"] == before + 3
        assert vehicle.params["MIS_TAKEOFF_ALT"] == 2.5
        gcs.conn.mav.command_long_send(0, 0, mav.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)
        broadcast = gcs.wait("COMMAND_ACK", 2.0, lambda m: m.get_srcSystem() == 1)
        assert broadcast is not None and broadcast.result == mav.MAV_RESULT_ACCEPTED
    finally:
        gcs.close()


def test_garbage_truncated_unknown_and_nan_input_survived(fleet: Fleet) -> None:
    vehicle = fleet.vehicles[2]
    port = fleet.config.listen_port(2)
    rng = random.Random(4)
    good = MavClient(f"udpout:127.0.0.1:{port}")
    packet = good.conn.mav.command_long_encode(3, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(
        good.conn.mav)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        before = vehicle.state.stats.get("dropped", 0)
        for size in (1, 7, 64, 280, 1400):
            sock.sendto(rng.randbytes(size), ("127.0.0.1", port))
        for cut in (3, 10, len(packet) - 1):
            sock.sendto(packet[:cut], ("127.0.0.1", port))
        sock.sendto(b"\xfd" * 300, ("127.0.0.1", port))
        corrupt = bytearray(packet)
        corrupt[-1] ^= 0xFF  # bad checksum
        sock.sendto(bytes(corrupt), ("127.0.0.1", port))
        # A valid frame with a message id no dialect knows.
        sock.sendto(bytes([0xFD, 2, 0, 0, 1, 200, 1, 0x39, 0x30, 0x00, 1, 2, 0x12, 0x34]),
                    ("127.0.0.1", port))
        gcs = good.conn.mav
        gcs.set_position_target_local_ned_send(0, 3, 1, 1, ACCEL_ONLY, 0, 0, 0, 0, 0, 0,
                                               NAN, 0.0, float("inf"), 0, 0)
        gcs.command_long_send(3, 1, mav.MAV_CMD_DO_SET_MODE, 0, NAN, NAN, NAN, 0, 0, 0, 0)
        assert good.wait("COMMAND_ACK", 2.0).result == mav.MAV_RESULT_DENIED
        gcs.param_set_send(3, 1, b"MPC_XY_VEL_MAX", float("inf"), 9)
        assert good.wait("PARAM_VALUE", 2.0).param_value == pytest.approx(12.0)
        time.sleep(0.3)
        stats = vehicle.state.stats
        assert stats["dropped"] - before >= 10
        assert stats["setpoint_non_finite"] >= 1 and stats["param_rejected"] >= 1
        assert math.isfinite(vehicle.state.position[0])
        # ...and it still flies and answers.
        assert good.command(3, mav.MAV_CMD_REQUEST_MESSAGE, 0.0).result == 0
        assert good.heartbeat(3, 2.0) is not None
    finally:
        sock.close()
        good.close()



ACCEL_YAW_RATE = 0b0000_0100_0011_1111  # acceleration + yaw rate: what the onboard agent sends
VELOCITY_ONLY = 0b0000_1101_1100_0111  # velocity only: the agent's watchdog brake


def test_offboard_acceleration_with_yaw_rate_tilt_and_velocity_brake(fleet: Fleet) -> None:
    client = agent_side(fleet, 3)
    vehicle = fleet.vehicles[3]
    try:
        vehicle.place((0.0, 0.0, -5.0))  # start in the air, holding
        assert client.command(4, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == 0

        def push(north: float, yaw_rate: float) -> None:
            client.conn.mav.set_position_target_local_ned_send(
                0, 4, 1, mav.MAV_FRAME_LOCAL_NED, ACCEL_YAW_RATE, 0, 0, 0, 0, 0, 0,
                north, 0.0, 0.0, 0.0, yaw_rate)

        push(0.0, 0.0)
        assert client.set_mode(4, 6, 0).result == mav.MAV_RESULT_ACCEPTED
        yaw0 = vehicle.state.yaw
        began = time.monotonic()
        while time.monotonic() - began < 1.0:
            push(2.0, 0.5)
            time.sleep(0.05)
        client.drain()  # older telemetry is still queued
        attitude = client.wait("ATTITUDE", 1.0)
        turned = time.monotonic() - began
        assert attitude.yaw - yaw0 == pytest.approx(0.5 * turned, abs=0.1)
        assert attitude.yawspeed == pytest.approx(0.5, abs=1e-3)
        # Tilt produces the 2 m/s^2 north at the current yaw: |tilt| = atan(2 / g).
        tilt = math.acos(math.cos(attitude.roll) * math.cos(attitude.pitch))
        assert tilt == pytest.approx(math.atan2(2.0, 9.80665), abs=0.02)
        assert attitude.pitch < 0.0  # mostly nose down: north is still mostly ahead
        position = client.wait("GLOBAL_POSITION_INT", 1.0)
        heading = math.radians(position.hdg / 100.0)
        assert math.cos(heading - vehicle.state.yaw) > 0.99
        assert vehicle.state.velocity[0] > 1.5
        for _ in range(40):  # brake: velocity setpoint zero
            client.conn.mav.set_position_target_local_ned_send(
                0, 4, 1, mav.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, 0, 0, 0, 0.0, 0.0, 0.0,
                0, 0, 0, 0, 0)
            time.sleep(0.05)
        assert math.hypot(*vehicle.state.velocity) < 0.2
        assert vehicle.state.mode is FlightMode.OFFBOARD
        client.command(4, mav.MAV_CMD_NAV_LAND)
    finally:
        client.close()



def test_reposition_by_command_int_and_flight_termination(fleet: Fleet) -> None:
    client = agent_side(fleet, 6)
    vehicle = fleet.vehicles[6]
    try:
        here = vehicle.state.geodetic
        target = ned_to_geodetic(vehicle.home, 4.0, -3.0, -6.0)

        def reposition() -> int:
            client.drain()
            client.conn.mav.command_int_send(
                7, 1, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, NAN,
                round(target.lat * 1e7), round(target.lon * 1e7), target.alt)
            ack = client.wait("COMMAND_ACK", 2.0,
                              lambda m: m.command == mav.MAV_CMD_DO_REPOSITION)
            return int(ack.result)

        assert here.alt == pytest.approx(300.0)
        assert reposition() == mav.MAV_RESULT_TEMPORARILY_REJECTED  # on the ground
        vehicle.place((0.0, 0.0, -6.0))
        assert client.command(7, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == 0
        assert reposition() == mav.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            p = vehicle.state.position
            if math.dist(p, (4.0, -3.0, -6.0)) < 0.2:
                break
            time.sleep(0.1)
        assert vehicle.state.position == pytest.approx((4.0, -3.0, -6.0), abs=0.2)
        assert vehicle.state.mode is FlightMode.LOITER
        # PROTOCOL_VERSION is not in pymavlink's dialects: the stub cannot send it.
        ack = client.command(7, mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1.0)
        assert ack.result == mav.MAV_RESULT_UNSUPPORTED
        assert client.command(7, mav.MAV_CMD_DO_FLIGHTTERMINATION, 1.0).result == 0  # falls
        deadline = time.monotonic() + 5.0
        while not vehicle.state.landed and time.monotonic() < deadline:
            time.sleep(0.1)
        state = vehicle.state
        assert state.landed and not state.armed and state.events.get("hard_landing") == 1
    finally:
        client.close()
