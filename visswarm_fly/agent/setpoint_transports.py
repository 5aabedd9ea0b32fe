"""The two ways the agent's setpoints reach PX4 through MAVSDK 4: one class each.

The vehicle (`agent.vehicle.Vehicle`) picks one at connection and never branches on it
again; it clamps every setpoint and decides who may send (the loop or the watchdog)
before a transport is called. Frames: local NED of the autopilot (m, m/s, m/s²), yaw in
degrees clockwise from north, yaw rate in rad/s clockwise (MAVLink's).

- `OffboardPluginSetpoints` (heading rate 0, the usual case): the Offboard plugin's
  setpoints, re-sent by MAVSDK at 20 Hz; acceleration setpoints carry no yaw.
- `DirectTargetSetpoints` (heading rate != 0): SET_POSITION_TARGET_LOCAL_NED sent by the
  agent itself through the MavlinkDirect plugin every control tick, with the type mask of
  acceleration + yaw rate (position + yaw rate for go-to, velocity for a brake), and
  offboard entered with MAV_CMD_DO_SET_MODE (PX4 custom main mode 6), as PX4 expects.

Every call is blocking and may raise only `VehicleError` (`guarded`).
"""

from __future__ import annotations

import json
import time
from typing import TYPE_CHECKING, Protocol

from pymavlink.dialects.v20.common import MAV_RESULT_ACCEPTED

from visswarm_fly.agent.mavsdk_calls import VehicleError, guarded
from visswarm_fly.agent.setpoints import (
    MASK_ACCEL_YAW_RATE,
    MASK_POSITION_YAW_RATE,
    MASK_VELOCITY_YAW_RATE,
    MAV_CMD_DO_SET_MODE,
    MAV_FRAME_LOCAL_NED,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    PX4_MAIN_MODE_OFFBOARD,
    Vec3,
)

if TYPE_CHECKING:  # MAVSDK itself is imported at connection (start-up cost)
    from mavsdk.plugins.mavlink_direct import MavlinkDirect
    from mavsdk.plugins.offboard import Offboard


class SetpointTransport(Protocol):
    def enter_offboard(self) -> None:
        """Switch to offboard (waits for the autopilot's answer: call it off the loop)."""

    def acceleration(self, accel_ned: Vec3, yaw_rate: float) -> None: ...

    def position(self, target_ned: Vec3, yaw_deg: float, yaw_rate: float) -> None: ...

    def brake(self, velocity_ned: Vec3, yaw_deg: float) -> None: ...

    def leave_for_hold(self) -> bool:
        """Stop sending; True when that already put the vehicle in Hold."""


class OffboardPluginSetpoints:
    """The Offboard plugin's setpoints (`offboard`: MAVSDK's sync Offboard plugin)."""

    def __init__(self, offboard: Offboard) -> None:
        self.offboard = offboard

    def enter_offboard(self) -> None:
        guarded("offboard", self.offboard.start)

    def acceleration(self, accel_ned: Vec3, yaw_rate: float) -> None:
        from mavsdk.plugins.offboard import AccelerationNed

        guarded("acceleration setpoint", self.offboard.set_acceleration_ned,
                AccelerationNed(*accel_ned))

    def position(self, target_ned: Vec3, yaw_deg: float, yaw_rate: float) -> None:
        from mavsdk.plugins.offboard import PositionNedYaw

        guarded("position setpoint", self.offboard.set_position_ned,
                PositionNedYaw(*target_ned, yaw_deg))

    def brake(self, velocity_ned: Vec3, yaw_deg: float) -> None:
        from mavsdk.plugins.offboard import VelocityNedYaw

        guarded("brake setpoint", self.offboard.set_velocity_ned,
                VelocityNedYaw(*map(float, velocity_ned), yaw_deg))

    def leave_for_hold(self) -> bool:
        if guarded("offboard state", self.offboard.is_active):
            guarded("offboard stop", self.offboard.stop)  # stops re-sending, switches to Hold
            return True
        return False


class DirectTargetSetpoints:
    """SET_POSITION_TARGET_LOCAL_NED through MavlinkDirect (`direct`: MAVSDK's sync
    MavlinkDirect plugin) to `system_id`; `boot`: the agent's monotonic start (s), the
    messages' time_boot_ms."""

    def __init__(self, direct: MavlinkDirect, system_id: int, boot: float) -> None:
        self.direct = direct
        self.system_id = system_id
        self.boot = boot

    def enter_offboard(self) -> None:
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        fields = {
            "target_system": self.system_id, "target_component": 1,
            "command": MAV_CMD_DO_SET_MODE, "confirmation": 0,
            "param1": float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
            "param2": float(PX4_MAIN_MODE_OFFBOARD), "param3": 0.0,
            "param4": 0.0, "param5": 0.0, "param6": 0.0, "param7": 0.0,
        }
        message = MavlinkMessage("COMMAND_LONG", 0, 0, self.system_id, 1, json.dumps(fields))
        ack = guarded("DO_SET_MODE offboard", self.direct.send_command, message)
        result = json.loads(ack.fields_json or "{}").get("result", -1)
        if result != MAV_RESULT_ACCEPTED:
            raise VehicleError(f"DO_SET_MODE offboard refused (MAV_RESULT {result})")

    def acceleration(self, accel_ned: Vec3, yaw_rate: float) -> None:
        self._send(MASK_ACCEL_YAW_RATE, acc=accel_ned, yaw_rate=yaw_rate)

    def position(self, target_ned: Vec3, yaw_deg: float, yaw_rate: float) -> None:
        self._send(MASK_POSITION_YAW_RATE, pos=target_ned, yaw_rate=yaw_rate)

    def brake(self, velocity_ned: Vec3, yaw_deg: float) -> None:
        self._send(MASK_VELOCITY_YAW_RATE, vel=velocity_ned)

    def leave_for_hold(self) -> bool:
        return False  # nothing re-sends on its own: the caller switches to Hold

    def _send(
        self,
        mask: int,
        pos: Vec3 = (0.0, 0.0, 0.0),
        vel: Vec3 = (0.0, 0.0, 0.0),
        acc: Vec3 = (0.0, 0.0, 0.0),
        yaw_rate: float = 0.0,
    ) -> None:
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        fields = {
            "time_boot_ms": int((time.monotonic() - self.boot) * 1000) & 0xFFFFFFFF,
            "target_system": self.system_id, "target_component": 1,
            "coordinate_frame": MAV_FRAME_LOCAL_NED, "type_mask": mask,
            "x": pos[0], "y": pos[1], "z": pos[2], "vx": vel[0], "vy": vel[1], "vz": vel[2],
            "afx": acc[0], "afy": acc[1], "afz": acc[2], "yaw": 0.0, "yaw_rate": yaw_rate,
        }
        message = MavlinkMessage(
            "SET_POSITION_TARGET_LOCAL_NED", 0, 0, self.system_id, 1, json.dumps(fields)
        )
        guarded("SET_POSITION_TARGET_LOCAL_NED", self.direct.send_message, message)


__all__ = ["DirectTargetSetpoints", "OffboardPluginSetpoints", "SetpointTransport"]
