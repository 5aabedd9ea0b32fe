"""COMMAND_LONG / COMMAND_INT handling with PX4's results, for one vehicle.

Every command addressed to the vehicle gets one COMMAND_ACK. A command repeated by the
same sender with the same parameters within REPEAT_WINDOW_S (MAVSDK retries when an ACK
is lost) is acknowledged again but not executed twice - as long as the first one was
ACCEPTED and the vehicle's mode and arming have not changed since (then the repeat is a
new request: e.g. OFFBOARD again after an offboard-loss failsafe). Rejected commands
are always evaluated afresh, since re-evaluating them cannot act twice.
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.sitl.flight import ACCEPTED, DENIED, TEMPORARILY_REJECTED, FlightModel
from visswarm_fly.sitl.geodesy import GeoPoint, geodetic_to_ned
from visswarm_fly.sitl.modes import MainMode, flight_mode_from_request
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.sitl.streams import StreamSchedule
from visswarm_fly.sitl.telemetry import TelemetryBuilder

UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FORCE_MAGIC = 21196  # param2 of ARM_DISARM that overrides the checks (PX4, MAVSDK kill)
REPEAT_WINDOW_S = 2.0
Params = tuple[float, float, float, float, float, float, float]


def _key(sender: tuple[int, int], command: int, params: tuple[float, ...]) -> bytes:
    return struct.pack("<BBH7f", sender[0], sender[1], command, *params)


class CommandContext(Protocol):
    """What the command handler reaches of its vehicle (`sitl.vehicle.Vehicle`): its
    flight model, home, parameters, message streams (s, the fleet's monotonic clock) and
    its MAVLink output."""

    now: float  # s
    model: FlightModel
    home: GeoPoint
    params: ParameterTable
    physics_dt: float  # s
    stats: Counter[str]
    telemetry: TelemetryBuilder
    mav: mavlink.MAVLink
    streams: StreamSchedule

    def send(self, msg: mavlink.MAVLink_message) -> None: ...
    def send_message(self, msgid: int) -> bool: ...
    def drop(self, kind: str, detail: str = "", key: str | None = None) -> None: ...
    def flush_notices(self) -> None: ...


class CommandHandler:
    """Executes commands on a vehicle's flight model and acknowledges them."""

    def __init__(self, vehicle: CommandContext) -> None:
        self.vehicle = vehicle
        self._recent: dict[bytes, tuple[float, tuple[object, bool]]] = {}
        self.handled: dict[int, int] = {}  # supported command id -> times executed

    def handle(self, msg: mavlink.MAVLink_message, command: int, params: tuple[float, ...],
               is_int: bool) -> None:
        v = self.vehicle
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        key = _key(sender, command, params)
        self._recent = {k: e for k, e in self._recent.items() if v.now - e[0] < REPEAT_WINDOW_S}
        situation = (v.model.mode, v.model.armed)
        if key in self._recent and self._recent[key][1] == situation:
            v.stats["command_repeats"] += 1
            self.ack(sender, command, ACCEPTED)
            return
        result = self.execute(command, params, is_int)  # type: ignore[arg-type]
        if result != UNSUPPORTED:  # a key per supported command only: a bounded map
            self.handled[command] = self.handled.get(command, 0) + 1
        if result == ACCEPTED:
            self._recent[key] = (v.now, (v.model.mode, v.model.armed))
        else:
            self._recent.pop(key, None)
        if result == UNSUPPORTED:
            v.drop("command_unsupported", f"command {command}", key=str(command))
        self.ack(sender, command, result)
        if result == ACCEPTED:
            self.after_ack(command, params)
        v.flush_notices()

    def ack(self, sender: tuple[int, int], command: int, result: int) -> None:
        self.vehicle.send(self.vehicle.mav.command_ack_encode(
            command, result, 0, 0, sender[0], sender[1]))

    def execute(self, command: int, p: Params, is_int: bool) -> int:
        v = self.vehicle
        model = v.model
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0):
                return DENIED
            force = round(p[1]) == FORCE_MAGIC if math.isfinite(p[1]) else False
            return model.arm(v.now) if p[0] == 1.0 else model.disarm(force)
        if command == mavlink.MAV_CMD_DO_FLIGHTTERMINATION:
            if not math.isfinite(p[0]):
                return DENIED
            # PX4: motors off at once, whatever the state (the vehicle falls).
            return model.disarm(force=True, reason="flight termination") if p[0] > 0.5 else (
                ACCEPTED)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return model.takeoff(p[6], v.home.alt)
        if command == mavlink.MAV_CMD_NAV_LAND:
            return model.land()
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return model.return_to_launch()
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            return self.set_mode(p)
        if command == mavlink.MAV_CMD_DO_REPOSITION:
            return self.reposition(p, is_int)
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self.set_interval(p)
        if command in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL):
            msgid = round(p[0]) if math.isfinite(p[0]) else -1
            return ACCEPTED if msgid in v.streams.intervals else DENIED
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return ACCEPTED if p[0] == 1.0 else DENIED
        if command == mavlink.MAV_CMD_GET_HOME_POSITION:
            return ACCEPTED
        return UNSUPPORTED

    def after_ack(self, command: int, p: tuple[float, ...]) -> None:
        """Replies that follow the ACK (PX4 sends the ACK first)."""
        v = self.vehicle
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            v.send_message(round(p[0]))
        elif command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            v.send_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        elif command == mavlink.MAV_CMD_GET_HOME_POSITION:
            v.send_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION)
        elif command == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            msgid = round(p[0])
            interval = v.streams.intervals[msgid]
            v.send(v.mav.message_interval_encode(msgid, round(interval * 1e6) if interval else -1))

    def set_mode(self, p: Params) -> int:
        v = self.vehicle
        if not all(math.isfinite(x) for x in p[:3]):
            return DENIED
        if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return DENIED  # PX4's base-mode-only switching is not modelled
        main, sub = round(p[1]), round(p[2])
        mode = flight_mode_from_request(main, sub)
        if mode is None:
            known = main in {m.value for m in MainMode}
            return TEMPORARILY_REJECTED if known else DENIED
        return v.model.set_mode(mode, v.now, v.home.alt)

    def reposition(self, p: Params, is_int: bool) -> int:
        """DO_REPOSITION: latitude/longitude in param5/6 (degE7 in COMMAND_INT), altitude
        AMSL in param7; NaN (or 0 in COMMAND_INT) keeps the current coordinate."""
        v = self.vehicle
        body = v.model.body
        here = v.telemetry.position(v.model)
        scale = 1e-7 if is_int else 1.0
        lat = p[4] * scale if math.isfinite(p[4]) and (p[4] != 0 or not is_int) else here.lat
        lon = p[5] * scale if math.isfinite(p[5]) and (p[5] != 0 or not is_int) else here.lon
        alt = p[6] if math.isfinite(p[6]) else here.alt
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return DENIED
        target = geodetic_to_ned(v.home, GeoPoint(lat, lon, alt))
        if target[2] > 0.0:
            target = (target[0], target[1], min(body.position[2], 0.0))
        if -target[2] > v.params["GF_MAX_VER_DIST"]:
            return DENIED  # above the stub's ceiling
        return v.model.reposition(target)

    def set_interval(self, p: Params) -> int:
        v = self.vehicle
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return DENIED
        msgid, interval_us = round(p[0]), p[1]
        if msgid not in v.streams.intervals:
            return DENIED
        if interval_us == -1:
            v.streams.intervals[msgid] = 0.0
        elif interval_us == 0:
            hz = v.streams.default_rates_hz[msgid]
            v.streams.intervals[msgid] = 1.0 / hz if hz > 0 else 0.0
        elif interval_us > 0:
            v.streams.intervals[msgid] = max(interval_us * 1e-6, v.physics_dt)
        else:
            return DENIED
        v.streams.next_due[msgid] = v.now
        return ACCEPTED
