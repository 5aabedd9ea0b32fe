"""A pilot's ground tool on a SITL vehicle's own MAVLink port (pymavlink): read its state,
command a landing. What a pilot does beside a flight, for a launched flight's checks."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from visswarm_fly.launch.ports import SITL_LISTEN_OFFSET

if TYPE_CHECKING:  # pymavlink is imported where a ground tool runs (its start-up cost)
    from pymavlink import mavutil
    from pymavlink.dialects.v20.common import MAVLink_message


@dataclass(frozen=True)
class VehicleState:
    armed: bool
    landed: bool  # EXTENDED_SYS_STATE says on the ground
    altitude: float  # m above home
    position_ned: tuple[float, float, float]  # m about its home


def _ground_tool(mav: int, index: int) -> mavutil.mavfile:
    from pymavlink import mavutil

    return mavutil.mavlink_connection(f"udpout:127.0.0.1:{mav + SITL_LISTEN_OFFSET + index}",
                                      source_system=252, source_component=190)


def vehicle_state(mav: int, index: int, timeout: float = 5.0) -> VehicleState | None:
    """Vehicle `index` as a ground tool on its port sees it (None: no answer)."""
    from pymavlink import mavutil

    conn = _ground_tool(mav, index)
    got: dict[str, MAVLink_message] = {}  # by message type
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end and len(got) < 3:
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                    mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = conn.recv_match(type=["HEARTBEAT", "EXTENDED_SYS_STATE", "LOCAL_POSITION_NED"],
                                  blocking=True, timeout=0.5)
            if msg is not None and msg.get_srcSystem() == index + 1:
                got[msg.get_type()] = msg
    finally:
        conn.close()
    if len(got) < 3:
        return None
    local = got["LOCAL_POSITION_NED"]
    return VehicleState(
        armed=bool(got["HEARTBEAT"].base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
        landed=got["EXTENDED_SYS_STATE"].landed_state == mavutil.mavlink.MAV_LANDED_STATE_ON_GROUND,
        altitude=-float(local.z),
        position_ned=(float(local.x), float(local.y), float(local.z)),
    )


def pilot_lands(mav: int, index: int) -> None:
    """A pilot's ground tool commands vehicle `index` to land (MAV_CMD_NAV_LAND)."""
    from pymavlink import mavutil

    conn = _ground_tool(mav, index)
    try:
        for _ in range(10):
            conn.mav.command_long_send(index + 1, 1, mavutil.mavlink.MAV_CMD_NAV_LAND, 0,
                                       0, 0, 0, float("nan"), float("nan"), float("nan"), 0)
            ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
            if ack is not None and ack.command == mavutil.mavlink.MAV_CMD_NAV_LAND:
                assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, ack
                return
    finally:
        conn.close()
    raise AssertionError(f"vehicle {index + 1}: NAV_LAND not acknowledged")
