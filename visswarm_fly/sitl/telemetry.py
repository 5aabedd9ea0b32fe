"""The messages a vehicle sends, built from its flight model (PX4's field conventions).

Positions: LOCAL_POSITION_NED is local NED about the vehicle's home (= PX4's EKF
origin); GLOBAL_POSITION_INT / GPS_RAW_INT give WGS84 lat/lon (degE7) and altitude
AMSL (mm) of the same point (see geodesy.py); HOME_POSITION is the home point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.sitl.flight import FlightModel
from visswarm_fly.sitl.geodesy import GeoPoint, ned_to_geodetic
from visswarm_fly.sitl.modes import FlightMode

# Sensors the stub reports present, enabled and healthy (SYS_STATUS); MAVSDK's health
# reads gyro/accel/mag calibration and global/local position (GPS) from these bits.
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
)
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
FLIGHT_SW_VERSION = (1 << 24) | (14 << 16) | (0 << 8) | 255  # "1.14.0 release", PX4 packing
UINT16_MAX = 0xFFFF
INT16_MAX = 0x7FFF


def base_mode(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT.base_mode as PX4 fills it for a mode."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode is FlightMode.POSCTL:
        flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    else:
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


def _int16(value: float) -> int:
    return int(max(-32768, min(32767, round(value))))


@dataclass
class TelemetryBuilder:
    """Builds each outgoing message of one vehicle."""

    mav: mavlink.MAVLink
    home: GeoPoint
    uid: int

    def build(self, msgid: int, model: FlightModel, boot_s: float,
              unix_s: float) -> mavlink.MAVLink_message | None:
        """The message `msgid` now, or None if the stub does not produce it."""
        builder = _BUILDERS.get(msgid)
        return None if builder is None else builder(self, model, boot_s, unix_s)

    def position(self, model: FlightModel) -> GeoPoint:
        p = model.body.position
        return ned_to_geodetic(self.home, p[0], p[1], p[2])

    def heartbeat(self, model: FlightModel, boot_s: float,
                  unix_s: float) -> mavlink.MAVLink_message:
        status = mavlink.MAV_STATE_ACTIVE if model.armed else mavlink.MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
            base_mode(model.mode, model.armed), model.mode.custom_mode, status)

    def sys_status(self, model: FlightModel, boot_s: float,
                   unix_s: float) -> mavlink.MAVLink_message:
        health = SENSORS | (mavlink.MAV_SYS_STATUS_PREARM_CHECK if model.armable else 0)
        present = SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
        return self.mav.sys_status_encode(
            present, present, health, 200, int(self.voltage(model) * 1000),
            1500 if model.armed else 50, int(model.battery_remaining * 100), 0, 0, 0, 0, 0, 0)

    def extended_sys_state(self, model: FlightModel, boot_s: float,
                           unix_s: float) -> mavlink.MAVLink_message:
        return self.mav.extended_sys_state_encode(
            mavlink.MAV_VTOL_STATE_UNDEFINED, model.landed_state())

    def local_position_ned(self, model: FlightModel, boot_s: float,
                           unix_s: float) -> mavlink.MAVLink_message:
        p, v = model.body.position, model.body.velocity
        return self.mav.local_position_ned_encode(
            int(boot_s * 1000) & 0xFFFFFFFF, p[0], p[1], p[2], v[0], v[1], v[2])

    def global_position_int(self, model: FlightModel, boot_s: float,
                            unix_s: float) -> mavlink.MAVLink_message:
        g, v = self.position(model), model.body.velocity
        heading = round(math.degrees(model.body.yaw) * 100) % 36000
        return self.mav.global_position_int_encode(
            int(boot_s * 1000) & 0xFFFFFFFF, round(g.lat * 1e7), round(g.lon * 1e7),
            round(g.alt * 1000), round((g.alt - self.home.alt) * 1000),
            _int16(v[0] * 100), _int16(v[1] * 100), _int16(v[2] * 100), heading)

    def attitude(self, model: FlightModel, boot_s: float, unix_s: float) -> mavlink.MAVLink_message:
        roll, pitch = model.body.tilt()
        return self.mav.attitude_encode(
            int(boot_s * 1000) & 0xFFFFFFFF, roll, pitch, model.body.yaw, 0.0, 0.0,
            model.body.yaw_rate)

    def attitude_quaternion(self, model: FlightModel, boot_s: float,
                            unix_s: float) -> mavlink.MAVLink_message:
        roll, pitch = model.body.tilt()
        q = euler_to_quaternion(roll, pitch, model.body.yaw)
        return self.mav.attitude_quaternion_encode(
            int(boot_s * 1000) & 0xFFFFFFFF, q[0], q[1], q[2], q[3], 0.0, 0.0,
            model.body.yaw_rate)

    def gps_raw_int(self, model: FlightModel, boot_s: float,
                    unix_s: float) -> mavlink.MAVLink_message:
        g, v = self.position(model), model.body.velocity
        speed = math.hypot(v[0], v[1])
        cog = round(math.degrees(math.atan2(v[1], v[0])) * 100) % 36000 if speed > 0.1 else 0
        return self.mav.gps_raw_int_encode(
            int(unix_s * 1e6), mavlink.GPS_FIX_TYPE_RTK_FIXED, round(g.lat * 1e7),
            round(g.lon * 1e7), round(g.alt * 1000), 30, 40, int(speed * 100), cog, 22,
            round(g.alt * 1000), 20, 30, 50, 0, 0)

    def system_time(self, model: FlightModel, boot_s: float,
                    unix_s: float) -> mavlink.MAVLink_message:
        """SYSTEM_TIME: the GNSS unix time (µs) and the boot time (ms), as PX4 sends it."""
        return self.mav.system_time_encode(int(unix_s * 1e6), int(boot_s * 1000) & 0xFFFFFFFF)

    def home_position(self, model: FlightModel, boot_s: float,
                      unix_s: float) -> mavlink.MAVLink_message:
        h = self.home
        return self.mav.home_position_encode(
            round(h.lat * 1e7), round(h.lon * 1e7), round(h.alt * 1000),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(unix_s * 1e6))

    def battery_status(self, model: FlightModel, boot_s: float,
                       unix_s: float) -> mavlink.MAVLink_message:
        cells = model.battery.cells
        cell_mv = int(self.voltage(model) / cells * 1000)
        voltages = [cell_mv] * cells + [UINT16_MAX] * (10 - cells)
        used = model.battery.capacity_mah * (1.0 - model.battery_remaining)
        return self.mav.battery_status_encode(
            0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, INT16_MAX,
            voltages, 1500 if model.armed else 50, int(used), -1,
            int(model.battery_remaining * 100))

    def autopilot_version(self, model: FlightModel, boot_s: float,
                          unix_s: float) -> mavlink.MAVLink_message:
        return self.mav.autopilot_version_encode(
            CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.uid,
            list(self.uid.to_bytes(8, "little")) + [0] * 10)

    @staticmethod
    def voltage(model: FlightModel) -> float:
        """Pack voltage, V: 4.2 V per cell full down to 3.5 V empty."""
        return model.battery.cells * (3.5 + 0.7 * model.battery_remaining)


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the ZYX Euler angles (rad), MAVLink's convention."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


_BUILDERS = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: TelemetryBuilder.heartbeat,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: TelemetryBuilder.sys_status,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: TelemetryBuilder.extended_sys_state,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: TelemetryBuilder.local_position_ned,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: TelemetryBuilder.global_position_int,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: TelemetryBuilder.attitude,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: TelemetryBuilder.attitude_quaternion,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: TelemetryBuilder.gps_raw_int,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: TelemetryBuilder.system_time,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: TelemetryBuilder.home_position,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: TelemetryBuilder.battery_status,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: TelemetryBuilder.autopilot_version,
}

# PX4's onboard-link rates, Hz (0: not streamed, sent on request).
DEFAULT_RATES_HZ: dict[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 10.0,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: 0.0,
}
