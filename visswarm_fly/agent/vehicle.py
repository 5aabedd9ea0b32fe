"""The autopilot link through MAVSDK 4: telemetry in, actions and offboard setpoints out.

This is the one place where frames change: MAVLink speaks NED and yaw clockwise from north,
the rest of the agent speaks local ENU about the mission origin (m, m/s) and heading ψ
counter-clockwise from east (`visswarm_fly.core.frames`). Geodetic positions from the
autopilot are converted to ENU about the mission origin here too (`fadar.geodesy`).

Why the synchronous MAVSDK plugin objects: `mavsdk.asyncio`'s plugins are thin
`run_in_executor` shims over exactly these objects. The watchdog must command the vehicle
from its own thread while the event loop is stalled, and two plugin instances on one
system would each keep their own setpoint stream, so the agent holds one set of sync
plugins, calls the quick ones (setpoint updates) directly and offloads the ones that wait
for an ACK (`asyncio.to_thread`). Telemetry callbacks run on MAVSDK's thread and only
update a locked snapshot.

Setpoint paths (see docs/agent.md): one `agent.setpoint_transports` class, chosen at
connection: the Offboard plugin's setpoints (heading rate 0, the usual case), or the agent's
own SET_POSITION_TARGET_LOCAL_NED through MavlinkDirect (heading rate != 0).
Every setpoint is clamped to the flight limits here, just before it leaves the process.
Who may send them is the vehicle's `authority` (`agent.vehicle_authority`): each setpoint
is checked and sent under its lock, and the watchdog's brake takes the stream under it.

Outsiders: MAVSDK's Transponder plugin hands over each ADSB_VEHICLE the autopilot forwards;
`agent.outsiders.OutsiderTable` turns it into ENU about the mission origin (the same
geodesy as the position), ignores a swarm agent's id (`swarm_ids`) and drops stale ones;
the snapshot carries the current ones (`VehicleSnapshot.outsiders`).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Callable, Collection
from typing import TYPE_CHECKING, ParamSpec, TypeVar

from numpy.typing import ArrayLike

from visswarm_fly.agent.mavsdk_calls import VehicleError, guarded
from visswarm_fly.agent.outsiders import OutsiderTable
from visswarm_fly.agent.setpoint_transports import (
    DirectTargetSetpoints,
    OffboardPluginSetpoints,
    SetpointTransport,
)
from visswarm_fly.agent.setpoints import (
    Limits,
    Vec3,
    acceleration_setpoint,
    position_setpoint,
)
from visswarm_fly.agent.telemetry import VehicleSnapshot, VehicleTelemetry
from visswarm_fly.agent.vehicle_authority import VehicleAuthority
from visswarm_fly.core.frames import heading_to_yaw
from visswarm_fly.decisions.safety import clamp_velocity, clamp_yaw_rate
from visswarm_fly.mission.schema import Origin

if TYPE_CHECKING:  # MAVSDK itself is imported at connection (start-up cost)
    from mavsdk import Mavsdk, System
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.telemetry import Telemetry
    from mavsdk.plugins.transponder import Transponder

P = ParamSpec("P")
T = TypeVar("T")

CALL_TIMEOUT = 5.0  # s: longest wait for an autopilot's answer (MAVSDK retries inside)


class Vehicle:
    """One vehicle through MAVSDK 4. `connect()` first; `close()` at the end."""

    def __init__(
        self,
        url: str,
        origin: Origin,
        limits: Limits,
        direct_setpoints: bool = False,
        swarm_ids: Collection[int] = (),
    ) -> None:
        self.url = url
        self.origin = origin
        self.limits = limits
        # True: fly SET_POSITION_TARGET_LOCAL_NED ourselves (heading rate != 0).
        self.direct_setpoints = direct_setpoints
        # The telemetry's own lock (`agent.telemetry`) is never held across a MAVSDK call;
        # the authority's lock guards who holds the setpoints and is held while one is sent.
        self.state = VehicleTelemetry(origin, swarm_ids)
        self.authority = VehicleAuthority()
        self._mavsdk: Mavsdk | None = None
        self._system: System | None = None
        self.system_id = 0
        self.telemetry: Telemetry | None = None
        self.action: Action | None = None
        self.setpoints: SetpointTransport | None = None  # chosen at connection
        self.transponder: Transponder | None = None  # None: this MAVSDK offers no ADS-B
        self._boot = time.monotonic()

    @property
    def outsiders(self) -> OutsiderTable:
        return self.state.outsiders

    @property
    def on_position(self) -> Callable[[], object] | None:
        return self.state.on_position

    @on_position.setter
    def on_position(self, callback: Callable[[], object] | None) -> None:
        self.state.on_position = callback

    @property
    def on_unix_time(self) -> Callable[[int], object] | None:
        return self.state.on_unix_time

    @on_unix_time.setter
    def on_unix_time(self, callback: Callable[[int], object] | None) -> None:
        self.state.on_unix_time = callback

    def snapshot(self) -> VehicleSnapshot:
        return self.state.snapshot()

    # ------------------------------------------------------------------ connection

    async def connect(self, timeout: float = 20.0) -> None:
        """Listen on `url`, wait for the autopilot, create plugins, subscribe telemetry."""
        from mavsdk import ComponentType, Configuration, Mavsdk
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.mavlink_direct import MavlinkDirect
        from mavsdk.plugins.offboard import Offboard
        from mavsdk.plugins.telemetry import Telemetry

        config = guarded(
            "configuration",
            Configuration.create_with_component_type,
            ComponentType.COMPANION_COMPUTER,
        )
        self._mavsdk = mavsdk = guarded("start", Mavsdk, config)
        await self._call("connection", mavsdk.add_any_connection_with_handle, self.url)
        # The callback form, so that a stop while waiting cancels cleanly (destroying Mavsdk
        # under a thread blocked in first_autopilot() crashes the process).
        loop = asyncio.get_running_loop()
        found: asyncio.Future[System | None] = loop.create_future()

        def settle(system: System | None) -> None:
            if not found.done():
                found.set_result(system)

        handle = guarded(
            "autopilot discovery",
            mavsdk.first_autopilot_async,
            timeout,
            lambda system: loop.call_soon_threadsafe(settle, system),
        )
        try:
            system = await found
        finally:
            guarded("autopilot discovery", mavsdk.cancel_first_autopilot, handle)
        if system is None:
            raise VehicleError(f"no autopilot on {self.url} within {timeout:g} s")
        self._system = system
        self.system_id = int(guarded("system id", system.get_system_id))
        self.telemetry = telemetry = guarded("telemetry plugin", Telemetry, system)
        self.action = guarded("action plugin", Action, system)
        if self.direct_setpoints:
            direct = guarded("mavlink direct plugin", MavlinkDirect, system)
            self.setpoints = DirectTargetSetpoints(direct, self.system_id, self._boot)
        else:
            self.setpoints = OffboardPluginSetpoints(
                guarded("offboard plugin", Offboard, system))
        with contextlib.suppress(VehicleError):  # outsiders are optional: fly without them
            self.transponder = guarded("transponder plugin", _transponder, system)
        guarded("telemetry subscriptions", self.state.subscribe, telemetry, system,
                self.transponder)
        self.state.mark_connected()


    async def wait_healthy(self, timeout: float = 30.0) -> None:
        """Wait until the autopilot reports a healthy global position and home."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            s = self.snapshot()
            if s.global_ok and s.home_ok and s.position is not None:
                return
            await asyncio.sleep(0.1)
        raise VehicleError(f"vehicle {self.system_id} not healthy within {timeout:g} s")

    # ------------------------------------------------------------------ actions

    async def _call(self, what: str, fn: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> T:
        """An autopilot call that waits for an answer, off the event loop, within
        `CALL_TIMEOUT` s."""
        try:
            async with asyncio.timeout(CALL_TIMEOUT):  # not wait_for: see agent/publishing.py
                return await asyncio.to_thread(guarded, what, fn, *args, **kwargs)
        except TimeoutError as error:
            raise VehicleError(f"{what}: no answer within {CALL_TIMEOUT:g} s") from error

    async def takeoff(self, altitude: float) -> None:
        """Arm and take off to `altitude` m above home."""
        self.authority.release()
        action = self._action()
        await self._call("set takeoff altitude", action.set_takeoff_altitude, altitude)
        await self._call("arm", action.arm)
        await self._call("takeoff", action.takeoff)

    async def hold(self) -> None:
        """Stop our setpoints and hold position (leaves offboard)."""
        await self._call("hold", self.hold_now)

    async def land(self) -> None:
        self.authority.release()
        await self._call("land", self._action().land)

    async def return_to_launch(self) -> None:
        self.authority.release()
        await self._call("return", self._action().return_to_launch)

    # ------------------------------------------------------------------ offboard

    async def enter_offboard(self) -> None:
        """Switch to offboard; a setpoint must have been sent just before (PX4 insists)."""
        await self._call("offboard", self._transport().enter_offboard)

    def _action(self) -> Action:
        if self.action is None:
            raise VehicleError("action: not connected")
        return self.action

    def _transport(self) -> SetpointTransport:
        if self.setpoints is None:
            raise VehicleError("setpoints: not connected")
        return self.setpoints

    def command_acceleration(self, accel_enu: ArrayLike, heading_rate: float) -> bool:
        """Send an acceleration (ENU m/s²) and heading rate (rad/s CCW); False if not ours."""
        s = self.snapshot()
        limits = self.limits
        (n, e, d), yaw_rate = acceleration_setpoint(accel_enu, s.velocity, heading_rate, limits)
        return self.authority.send_for_loop(
            lambda: self._transport().acceleration((n, e, d), yaw_rate))

    def local_ned_of(self, position_enu: ArrayLike) -> Vec3 | None:
        """A mission ENU position (m) in the autopilot's local NED frame (None: unknown)."""
        s = self.snapshot()
        if s.local_enu is None or s.local_ned is None:
            return None
        return position_setpoint(position_enu, s.local_enu, s.local_ned)

    def command_position_ned(self, target_ned: Vec3, heading_rate: float = 0.0) -> bool:
        """Fly to a position in the autopilot's local NED (m); False if not ours to send."""
        n, e, d = (float(x) for x in target_ned)
        yaw_deg = math.degrees(heading_to_yaw(self.snapshot().heading))
        rate = -clamp_yaw_rate(heading_rate, self.limits.max_yaw_rate)  # CW, MAVLink's
        return self.authority.send_for_loop(
            lambda: self._transport().position((n, e, d), yaw_deg, rate))

    # ------------------------------------------------------------------ watchdog side (any thread)

    def brake_now(self) -> None:
        """Zero-velocity setpoint, taking the setpoints from the loop (thread-safe, no loop)."""
        x, y, z = (float(c) for c in clamp_velocity((0.0, 0.0, 0.0), self.limits.max_speed))
        yaw = math.degrees(heading_to_yaw(self.snapshot().heading))
        self.authority.brake_for_watchdog(lambda: self._transport().brake((x, y, z), yaw))

    def hold_now(self) -> None:
        """Stop our setpoints and switch to hold (blocking; thread-safe)."""
        self.authority.release()
        if not self._transport().leave_for_hold():
            guarded("hold", self._action().hold)

    def close(self) -> None:
        self.authority.release()
        if self._mavsdk is not None:
            with contextlib.suppress(VehicleError):
                guarded("close", self._mavsdk.destroy)
            self._mavsdk = None


def _transponder(system: System) -> Transponder:
    """MAVSDK's Transponder plugin on `system` (ADSB_VEHICLE in)."""
    from mavsdk.plugins.transponder import Transponder

    return Transponder(system)
