"""One simulated vehicle on MAVLink: parses what arrives, obeys it, streams telemetry.

It wraps a FlightModel (the state machine and physics, flight.py) with PX4's MAVLink
behaviour: COMMAND_LONG/COMMAND_INT with COMMAND_ACK (`sitl.commands`), the parameter
protocol (`sitl.param_protocol`), offboard setpoints, message intervals (`sitl.streams`).
Bad input (garbage, truncated or unknown packets, non-finite fields, another system's
commands) is dropped and counted in `stats`, logged once per kind, and never reaches the
flight model.
All calls happen on the fleet's scheduler thread under the fleet lock.
"""

from __future__ import annotations

import logging
import threading
from collections import Counter
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.sitl.commands import CommandHandler
from visswarm_fly.sitl.flight import BatteryConfig, FlightModel
from visswarm_fly.sitl.geodesy import GeoPoint
from visswarm_fly.sitl.link import Address, VehicleLink
from visswarm_fly.sitl.modes import FlightMode
from visswarm_fly.sitl.param_protocol import ParameterProtocol
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.sitl.physics import Vec3, WindConfig
from visswarm_fly.sitl.setpoints import SetpointRejected, decode_setpoint
from visswarm_fly.sitl.streams import StreamSchedule
from visswarm_fly.sitl.telemetry import TelemetryBuilder
from visswarm_fly.sitl.traffic import ADSB_VEHICLE, TrafficClock

log = logging.getLogger("visswarm_fly.sitl")
COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1
MAX_DROP_DETAILS = 32  # distinct message/command ids remembered per kind of drop


@dataclass(frozen=True)
class VehicleState:
    """A snapshot of one vehicle for tests and tools. Local NED about its home (m, m/s)."""

    sysid: int
    time_s: float  # since boot
    position: Vec3
    velocity: Vec3
    acceleration: Vec3  # lagged thrust acceleration, m/s^2
    yaw: float  # rad, clockwise from north
    mode: FlightMode
    armed: bool
    landed: bool
    battery_remaining: float  # 0..1
    home: GeoPoint
    geodetic: GeoPoint
    events: dict[str, int]
    stats: dict[str, int]


def _reset_parser(parser: mavlink.MAVLink) -> None:
    # UDP datagrams are independent: never let a truncated packet swallow the next one.
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = mavlink.HEADER_LEN_V1 + 2
    parser.have_prefix_error = False


class Vehicle:
    """A PX4-like vehicle: system id `sysid`, component 1, on `link`."""

    def __init__(self, sysid: int, home: GeoPoint, link: VehicleLink, boot_time: float,
                 boot_unix: float, params: ParameterTable | None = None, lag_tau: float = 0.1,
                 wind: WindConfig | None = None, battery: BatteryConfig | None = None,
                 physics_hz: float = 100.0, uid: int | None = None,
                 lock: threading.RLock | None = None,
                 traffic: TrafficClock | None = None) -> None:
        self.lock = lock or threading.RLock()
        self.sysid = sysid
        self.home = home
        self.link = link
        self.boot_time = boot_time
        self.boot_unix = boot_unix
        self.physics_dt = 1.0 / physics_hz
        self.params = params or ParameterTable()
        self.model = FlightModel(self.params, lag_tau=lag_tau, wind=wind, battery=battery)
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT_ID)
        self.parser = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT_ID)
        self.parser.robust_parsing = True
        self.uid = uid if uid is not None else (0x5653_5449_0000_0000 | sysid)
        self.telemetry = TelemetryBuilder(self.mav, home, self.uid)
        self.stats: Counter[str] = Counter()
        self._logged: set[str] = set()
        # kind -> id -> count, at most MAX_DROP_DETAILS ids a kind (the rest as "other"):
        # which unknown messages or commands arrive, without a key per id in `stats`.
        self.drop_details: dict[str, Counter[str]] = {}
        # Scripted outsiders (sitl.traffic): ADSB_VEHICLE is then a stream of its own, at
        # the script's rate per outsider, and SET_MESSAGE_INTERVAL changes it as any other.
        self.traffic = traffic if traffic is not None and traffic.script.traffic else None
        self.streams = StreamSchedule(
            sysid, boot_time, self.traffic.script.rate_hz if self.traffic is not None else None)
        self.commands = CommandHandler(self)
        self.parameters = ParameterProtocol(self)
        self.now = boot_time

    # -- time -----------------------------------------------------------------
    def boot_seconds(self, now: float) -> float:
        return now - self.boot_time

    def unix_seconds(self, now: float) -> float:
        """The GNSS unix time (s) at `now` (s, the fleet's monotonic clock)."""
        return self.boot_unix + (now - self.boot_time)

    def set_unix_at(self, now: float, unix: float) -> None:
        """The GNSS time is `unix` (s) at `now` (s, monotonic) from here on: the fleet's
        real-time loop keeps it on the host's wall clock (`Fleet.run`)."""
        self.boot_unix = unix - (now - self.boot_time)

    def tick(self, now: float) -> None:
        """One physics step ending at `now`, then every telemetry stream that is due."""
        self.step(now)
        self.send_due(now)

    def step(self, now: float) -> None:
        """One physics step ending at `now` (s, monotonic)."""
        self.now = now
        self.model.step(now, self.physics_dt)

    @property
    def intervals(self) -> dict[int, float]:
        """Each telemetry stream's interval: msgid -> s (0: off)."""
        return self.streams.intervals

    def send_due(self, now: float) -> None:
        """Send the telemetry that is due at `now`, one message per stream per tick
        (`StreamSchedule.due`: a stream behind catches up or drops its backlog)."""
        self.now = max(self.now, now)
        self.flush_notices()
        for msgid in self.streams.due(now):
            self.send_message(msgid)

    def flush_notices(self) -> None:
        while self.model.notices:
            severity, text = self.model.notices.pop(0)
            self.send(self.mav.statustext_encode(severity, text[:50].encode("ascii", "replace")))

    # -- sending ----------------------------------------------------------------
    def send(self, msg: mavlink.MAVLink_message) -> None:
        packet = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.link.send(packet)

    def send_message(self, msgid: int) -> bool:
        if msgid == ADSB_VEHICLE:
            return self.send_traffic()
        msg = self.telemetry.build(msgid, self.model, self.boot_seconds(self.now),
                                   self.unix_seconds(self.now))
        if msg is None:
            return False
        self.send(msg)
        return True

    def send_traffic(self) -> bool:
        """One ADSB_VEHICLE per outsider present now (False: none is)."""
        if self.traffic is None:
            return False
        reports = self.traffic.reports(self.mav, self.now)
        for msg in reports:
            self.send(msg)
        self.stats["adsb_reports"] += len(reports)
        return bool(reports)

    # -- receiving --------------------------------------------------------------
    def receive(self, data: bytes, address: Address, now: float) -> None:
        """Handle one UDP datagram from `address`."""
        self.now = now
        _reset_parser(self.parser)
        try:
            messages = self.parser.parse_buffer(data) or []
        except Exception as error:  # pymavlink raises for some malformed input
            self.drop("parse_error", repr(error))
            return
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                self.drop("bad_data", str(getattr(msg, "reason", "")))
                continue
            self.stats["messages_in"] += 1
            self.link.add_peer(address)
            self.link.record_incoming(bytes(msg.get_msgbuf()))
            try:
                self.dispatch(msg)
            except Exception as error:  # a bug must not stop the vehicle: count it, log it
                self.drop("handler_error", f"{msg.get_type()}: {error!r}")
        if len(data) > 0 and not messages:
            self.drop("incomplete_packet", f"{len(data)} bytes without a whole packet")

    def drop(self, kind: str, detail: str = "", key: str | None = None) -> None:
        """Count a dropped input under `kind` (one of a fixed set; the id of an unknown
        message or command goes in `key`, kept in the bounded `drop_details`); log the
        first of each kind only."""
        self.stats[kind] += 1
        self.stats["dropped"] += 1
        if key is not None:
            ids = self.drop_details.setdefault(kind, Counter())
            ids[key if key in ids or len(ids) < MAX_DROP_DETAILS else "other"] += 1
        if kind not in self._logged:
            self._logged.add(kind)
            log.warning("vehicle %d: dropped %s (%s); further ones only counted",
                        self.sysid, kind, detail)

    def addressed_to_me(self, msg: mavlink.MAVLink_message) -> bool:
        """Broadcast (0) or this system, component 0 or 1."""
        target_system = int(getattr(msg, "target_system", 0))
        target_component = int(getattr(msg, "target_component", 0))
        return target_system in (0, self.sysid) and target_component in (0, COMPONENT_ID)

    def dispatch(self, msg: mavlink.MAVLink_message) -> None:
        kind = msg.get_type()
        if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == COMPONENT_ID:
            self.drop("own_echo")
            return
        if kind in ("HEARTBEAT", "REQUEST_DATA_STREAM", "SYSTEM_TIME", "PING",
                    "RADIO_STATUS", "MANUAL_CONTROL"):
            self.stats[kind.lower()] += 1  # harmless; PX4 ignores these on this link too
            return
        handler = getattr(self, f"on_{kind.lower()}", None)
        if handler is None:
            self.drop("unhandled_message", kind, key=kind)
            return
        if not self.addressed_to_me(msg):
            self.drop("not_for_me", kind)
            return
        handler(msg)

    def on_command_long(self, msg: mavlink.MAVLink_command_long_message) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                  msg.param7)
        self.commands.handle(msg, int(msg.command), tuple(float(p) for p in params), False)

    def on_command_int(self, msg: mavlink.MAVLink_command_int_message) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y),
                  msg.z)
        self.commands.handle(msg, int(msg.command), tuple(float(p) for p in params), True)

    def on_set_position_target_local_ned(
        self, msg: mavlink.MAVLink_set_position_target_local_ned_message
    ) -> None:
        body = self.model.body
        try:
            setpoint = decode_setpoint(msg, (body.position[0], body.position[1],
                                             body.position[2]), body.yaw)
        except SetpointRejected as rejected:
            self.drop(str(rejected), f"type_mask {msg.type_mask} frame {msg.coordinate_frame}")
            return
        self.stats["setpoints"] += 1
        self.model.offboard_setpoint(setpoint, self.now)

    def on_param_request_list(self, msg: mavlink.MAVLink_param_request_list_message) -> None:
        self.parameters.request_list(msg)

    def on_param_request_read(self, msg: mavlink.MAVLink_param_request_read_message) -> None:
        self.parameters.request_read(msg)

    def on_param_set(self, msg: mavlink.MAVLink_param_set_message) -> None:
        self.parameters.set(msg)

    def on_timesync(self, msg: mavlink.MAVLink_timesync_message) -> None:
        if int(msg.tc1) == 0:  # a request: answer with our clock, echo theirs
            self.send(self.mav.timesync_encode(int(self.boot_seconds(self.now) * 1e9),
                                               int(msg.ts1)))

    def on_mission_request_list(self, msg: mavlink.MAVLink_mission_request_list_message) -> None:
        # No mission storage: an empty list keeps QGroundControl and MAVProxy content.
        self.send(self.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                int(getattr(msg, "mission_type", 0))))

    # -- in-process API (any thread) ---------------------------------------------
    @property
    def state(self) -> VehicleState:
        """A consistent snapshot, safe to read while the fleet runs."""
        with self.lock:
            return self.snapshot()

    def set_wind(self, wind: WindConfig | None) -> None:
        """Replace the wind (None: calm)."""
        with self.lock:
            self.model.body.set_wind(wind)

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter directly, as a PARAM_SET would."""
        with self.lock:
            return self.params.set(name, value)

    def place(self, position: Vec3, velocity: Vec3 = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        """Teleport the airframe (local NED about home), keeping mode and arming."""
        with self.lock:
            self.model.set_state(position, velocity, yaw)

    def snapshot(self) -> VehicleState:
        body = self.model.body
        p, v, a = body.position, body.velocity, body.thrust_accel
        return VehicleState(
            sysid=self.sysid, time_s=self.boot_seconds(self.now),
            position=(p[0], p[1], p[2]), velocity=(v[0], v[1], v[2]),
            acceleration=(a[0], a[1], a[2]),
            yaw=body.yaw, mode=self.model.mode, armed=self.model.armed,
            landed=self.model.on_ground, battery_remaining=self.model.battery_remaining,
            home=self.home, geodetic=self.telemetry.position(self.model),
            events=dict(self.model.events), stats=dict(self.stats))

