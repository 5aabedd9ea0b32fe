"""The autopilot port: what the agent asks of its vehicle.

Two implementations: `agent.vehicle.Vehicle` (MAVSDK 4 to a real or SITL autopilot) and
`rehearsal.model_vehicle.ModelVehicle` (the SITL stub's vehicle model in process, on
virtual time). Frames as in `agent.vehicle`: ENU about the mission origin for the agent,
the autopilot's local NED for position setpoints.

Who may send setpoints is the port's `authority` (`agent.vehicle_authority`), the one
holder of who commands the vehicle: the port checks and sends each setpoint of the loop
and the watchdog's brake through it, and releases it on take-off, hold, land and return.

Outsiders (aircraft not of the swarm, heard over ADS-B) come in the snapshot
(`VehicleSnapshot.outsiders`, stale ones dropped; the rehearsal's model hears the
mission's scripted traffic as the SITL stub reports it). A port that hears them holds an
`OutsiderTable`
(`outsider_table(port)`), whose `on_change` the agent sets to log `outsider` events.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from numpy.typing import ArrayLike

from visswarm_fly.agent.outsiders import OutsiderTable
from visswarm_fly.agent.setpoints import Vec3
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.agent.vehicle_authority import VehicleAuthority


class AutopilotPort(Protocol):
    system_id: int
    direct_setpoints: bool
    on_position: Callable[[], object] | None
    on_unix_time: Callable[[int], object] | None
    authority: VehicleAuthority  # who may send setpoints; every setpoint goes through it

    async def connect(self, timeout: float = 20.0) -> None: ...
    async def wait_healthy(self, timeout: float = 30.0) -> None: ...
    def snapshot(self) -> VehicleSnapshot: ...
    async def takeoff(self, altitude: float) -> None: ...
    async def hold(self) -> None: ...
    async def land(self) -> None: ...
    async def enter_offboard(self) -> None: ...
    def command_acceleration(self, accel_enu: ArrayLike, heading_rate: float) -> bool: ...
    def local_ned_of(self, position_enu: ArrayLike) -> Vec3 | None: ...
    def command_position_ned(self, target_ned: Vec3, heading_rate: float = 0.0) -> bool: ...
    def brake_now(self) -> None: ...
    def hold_now(self) -> None: ...
    def close(self) -> None: ...


def outsider_table(port: AutopilotPort) -> OutsiderTable | None:
    """The port's table of outsiders heard over ADS-B, None if it hears none."""
    table = getattr(port, "outsiders", None)
    return table if isinstance(table, OutsiderTable) else None
