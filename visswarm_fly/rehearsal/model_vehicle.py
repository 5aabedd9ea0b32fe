"""The autopilot port of a rehearsed agent: the SITL stub's own vehicle model, in process.

`ModelVehicle` offers the onboard agent what `agent.vehicle.Vehicle` offers it through
MAVSDK (telemetry snapshots, arm and take off, hold, land, offboard setpoints, the
watchdog's brake and hold), with the same clamps (`agent.setpoints`) and the same frames,
over `sitl.flight.FlightModel`: PX4-like modes, arming, the offboard-loss failsafe with
`COM_OF_LOSS_T` / `COM_OBL_RC_ACT` and the rest of the stub's parameters at their values.
Who may send setpoints is its `authority` (`agent.vehicle_authority`), as the real one's.

What MAVSDK's threads do in a real agent process runs on the agent's own node loop here,
so it stops when the agent is frozen or killed, as it would: telemetry arrives at 30 Hz
(`TELEMETRY_HZ`), SYSTEM_TIME at 1 Hz, and the offboard plugin re-sends the last
setpoint at 20 Hz. A real autopilot streams on its own schedule, not on its agent's control
tick: each link's telemetry runs `telemetry_phase` s (in [0, 1/TELEMETRY_HZ)) after the
instant it connected, which `FleetModel` draws from its seed (without one: 0, telemetry on
the tick, the agent's own state never older than the tick). `FleetModel` steps every
vehicle's physics on a node of its own, at the stub's physics rate. A cut autopilot link
(`link_up = False`) stops telemetry and setpoints both ways; the connection drops after
`HEARTBEAT_TIMEOUT_S`, and a call that waits for an answer fails after `CALL_TIMEOUT` s,
as MAVSDK's do.

Outsiders: with the mission's `world.traffic` (`rehearsal.traffic.RehearsalTraffic`), the
vehicle hears the stub's ADSB_VEHICLE reports on its stream's schedule (the stub's rate,
not while the link is cut) and offers each, as MAVSDK's Transponder plugin gives it, to its
`agent.outsiders.OutsiderTable` (`outsiders`, a swarm id's ignored): the snapshot carries
the current ones (`VehicleSnapshot.outsiders`, stale ones dropped), as the real vehicle's.

Frames: the model flies local NED about its home; the agent sees ENU about the mission
origin through the same geodesy as a real autopilot's GLOBAL_POSITION_INT.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Collection

import numpy as np
from numpy.typing import ArrayLike

from visswarm_fly.agent.mavsdk_calls import VehicleError
from visswarm_fly.agent.outsiders import OutsiderTable
from visswarm_fly.agent.setpoints import Limits, Vec3, acceleration_setpoint, position_setpoint
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.agent.vehicle import CALL_TIMEOUT
from visswarm_fly.agent.vehicle_authority import VehicleAuthority
from visswarm_fly.core.frames import ned_to_enu, yaw_to_heading
from visswarm_fly.decisions.safety import clamp_velocity
from visswarm_fly.fadar.geodesy import enu_to_geodetic, point_to_enu
from visswarm_fly.mission.schema import Mission, Origin
from visswarm_fly.rehearsal.traffic import RehearsalTraffic
from visswarm_fly.sitl.control import NAN, Setpoint
from visswarm_fly.sitl.flight import ACCEPTED, FlightModel
from visswarm_fly.sitl.geodesy import GeoPoint, ned_to_geodetic, ned_to_lat_lon_alt
from visswarm_fly.sitl.modes import FlightMode
from visswarm_fly.sitl.params import ParameterTable
from visswarm_fly.sitl.physics import AirframeSet
from visswarm_fly.timebase import Clock

TELEMETRY_HZ = 30.0  # GLOBAL_POSITION_INT as the agent asks for it
SYSTEM_TIME_HZ = 1.0
RESEND_HZ = 20.0  # MAVSDK's offboard plugin re-sends the last setpoint
HEARTBEAT_TIMEOUT_S = 3.0  # MAVSDK calls a system gone after this long without a message
PHYSICS_HZ = 100.0  # the SITL stub's default physics rate
TELEMETRY_STREAM = 0x7E1E  # the telemetry phases' own random stream next to the seed
MODE_NAMES = {
    FlightMode.POSCTL: "POSCTL", FlightMode.OFFBOARD: "OFFBOARD", FlightMode.TAKEOFF: "TAKEOFF",
    FlightMode.LOITER: "HOLD", FlightMode.RTL: "RETURN_TO_LAUNCH", FlightMode.LAND: "LAND",
}  # MAVSDK's telemetry.FlightMode names


class ModelVehicle:
    """One agent's autopilot link to its vehicle model (the `agent.vehicle.Vehicle` port)."""

    def __init__(
        self,
        sysid: int,
        model: FlightModel,
        home: GeoPoint,
        origin: Origin,
        limits: Limits,
        clock: Clock,
        telemetry_phase: float = 0.0,
        traffic: RehearsalTraffic | None = None,
        swarm_ids: Collection[int] = (),
    ) -> None:
        self.system_id = sysid
        self.telemetry_phase = telemetry_phase  # s after connecting, before the 30 Hz stream
        self.model = model
        self.home = home
        self.origin = origin
        self.limits = limits
        self.clock = clock
        self.direct_setpoints = False  # one setpoint path here (the offboard plugin's)
        self.link_up = True  # the autopilot link (a `link:` fault cuts it)
        self.on_position: Callable[[], object] | None = None
        self.on_unix_time: Callable[[int], object] | None = None
        self.traffic = traffic  # the stub's ADSB_VEHICLE reports (None: no outsider)
        # ADSB_VEHICLE reports -> outsiders; a swarm id's are ignored. `outsiders.on_change`
        # is told each heard / gone (the agent's `outsider` events).
        self.outsiders = OutsiderTable(origin, swarm_ids)
        self.authority = VehicleAuthority()  # who may send setpoints (the loop's counted)
        self._offboard_active = False  # MAVSDK's offboard plugin started (it re-sends)
        self._last: Setpoint | None = None
        self._state = VehicleSnapshot()
        self._heard = -math.inf  # monotonic s of the last message from the autopilot
        self._tasks: list[asyncio.Task[None]] = []

    # ------------------------------------------------------------------ connection

    async def connect(self, timeout: float = 20.0) -> None:
        """Start MAVSDK's work on this loop: telemetry, SYSTEM_TIME, setpoint re-sending."""
        loop = asyncio.get_running_loop()
        self._tasks = [
            loop.create_task(self._every(1.0 / TELEMETRY_HZ, self._telemetry,
                                         first=self.telemetry_phase)),
            loop.create_task(self._every(1.0 / SYSTEM_TIME_HZ, self._system_time)),
            loop.create_task(self._every(1.0 / RESEND_HZ, self._resend)),
        ]
        if self.traffic is not None:
            self._tasks.append(loop.create_task(self._adsb_stream(self.traffic)))
        self._telemetry()

    async def _every(self, period: float, work: Callable[[], None], first: float = 0.0) -> None:
        if first > 0.0:
            await asyncio.sleep(first)
        while True:
            await asyncio.sleep(period)
            work()

    async def _adsb_stream(self, traffic: RehearsalTraffic) -> None:
        """The stub's ADSB_VEHICLE stream to this link, each report offered on arrival."""
        while True:
            await asyncio.sleep(traffic.next_due(self.system_id, self.clock.monotonic())
                                - self.clock.monotonic())
            if self.link_up:
                now = self.clock.monotonic()
                for report in traffic.reports(now):
                    self.outsiders.offer(report, now)

    async def wait_healthy(self, timeout: float = 30.0) -> None:
        end = self.clock.monotonic() + timeout
        while self.clock.monotonic() < end:
            if self._state.position is not None and self._state.global_ok:
                return
            await asyncio.sleep(0.1)
        raise VehicleError(f"vehicle {self.system_id} not healthy within {timeout:g} s")

    def close(self) -> None:
        self.authority.release()
        for task in self._tasks:
            task.cancel()

    # ------------------------------------------------------------------ telemetry

    def _telemetry(self) -> None:
        now = self.clock.monotonic()
        if not self.link_up:
            if now - self._heard > HEARTBEAT_TIMEOUT_S and self._state.connected:
                self._state = _replace(self._state, connected=False)
            return
        self._heard = now
        m = self.model
        n, e, d = m.body.position  # floats, as are the velocity's
        lat, lon, alt = ned_to_lat_lon_alt(self.home, n, e, d)
        enu = np.array(point_to_enu(lat, lon, alt, self.origin))
        v_ned = tuple(m.body.velocity)
        self._state = VehicleSnapshot(
            connected=True, telemetry_stamp=now, position_stamp=now, position=enu,
            lat=lat, lon=lon, alt=alt, relative_alt=alt - self.home.alt,
            velocity_stamp=now, velocity=ned_to_enu(v_ned),
            velocity_ned=v_ned,  # type: ignore[arg-type]
            local_ned=np.array([n, e, d]), local_enu=enu,
            heading=yaw_to_heading(m.body.yaw), armed=m.armed, in_air=not m.on_ground,
            flight_mode=MODE_NAMES.get(m.mode, "UNKNOWN"),
            battery=100.0 * m.battery_remaining, fix_type=6, global_ok=True, home_ok=True,
        )
        if self.on_position is not None:
            self.on_position()

    def _system_time(self) -> None:
        if self.link_up and self.on_unix_time is not None:
            self.on_unix_time(int(self.clock.time() * 1e6))

    def snapshot(self) -> VehicleSnapshot:
        outsiders = self.outsiders.current(self.clock.monotonic())
        return _replace(self._state, outsiders=outsiders) if outsiders else self._state

    # ------------------------------------------------------------------ actions

    async def _answer(self, what: str, act: Callable[[], int]) -> None:
        """An autopilot call that waits for its ACK (none on a cut link: a timeout)."""
        if not self.link_up:
            await asyncio.sleep(CALL_TIMEOUT)
            raise VehicleError(f"{what}: no answer within {CALL_TIMEOUT:g} s")
        await asyncio.sleep(0.0)  # the ACK comes back through the loop, as MAVSDK's does
        result = act()
        if result != ACCEPTED:
            raise VehicleError(f"{what}: refused (MAV_RESULT {result})")

    async def takeoff(self, altitude: float) -> None:
        self.authority.release()
        await self._answer("set takeoff altitude",
                           lambda: ACCEPTED if self.model.params.set("MIS_TAKEOFF_ALT", altitude)
                           else 1)
        await self._answer("arm", lambda: self.model.arm(self.clock.monotonic()))
        await self._answer("takeoff", lambda: self.model.takeoff(NAN, self.home.alt))

    async def hold(self) -> None:
        await self._answer("hold", self._hold_result)

    async def land(self) -> None:
        self.authority.release()
        await self._answer("land", self.model.land)

    async def return_to_launch(self) -> None:
        self.authority.release()
        await self._answer("return", self.model.return_to_launch)

    # ------------------------------------------------------------------ offboard

    async def enter_offboard(self) -> None:
        def start() -> int:
            result = self.model.set_mode(FlightMode.OFFBOARD, self.clock.monotonic(),
                                         self.home.alt)
            self._offboard_active = result == ACCEPTED
            return result

        await self._answer("offboard", start)

    def _send(self, setpoint: Setpoint) -> None:
        self._last = setpoint
        if self.link_up:
            self.model.offboard_setpoint(setpoint, self.clock.monotonic())

    def _resend(self) -> None:
        if self._offboard_active and self.authority.current.stream_held and self._last is not None:
            self._send(self._last)

    def command_acceleration(self, accel_enu: ArrayLike, heading_rate: float) -> bool:
        (n, e, d), _ = acceleration_setpoint(accel_enu, self._state.velocity, heading_rate,
                                             self.limits)
        return self.authority.send_for_loop(lambda: self._send(Setpoint(acceleration=(n, e, d))))

    def local_ned_of(self, position_enu: ArrayLike) -> Vec3 | None:
        s = self._state
        if s.local_enu is None or s.local_ned is None:
            return None
        return position_setpoint(position_enu, s.local_enu, s.local_ned)

    def command_position_ned(self, target_ned: Vec3, heading_rate: float = 0.0) -> bool:
        n, e, d = (float(x) for x in target_ned)
        return self.authority.send_for_loop(
            lambda: self._send(Setpoint(position=(n, e, d), yaw=self.model.body.yaw)))

    # ------------------------------------------------------------------ watchdog side

    def brake_now(self) -> None:
        zero = clamp_velocity((0.0, 0.0, 0.0), self.limits.max_speed)
        x, y, z = (float(c) for c in zero)
        self.authority.brake_for_watchdog(
            lambda: self._send(Setpoint(velocity=(x, y, z), yaw=self.model.body.yaw)))

    def _hold_result(self) -> int:
        self.authority.release()
        self._offboard_active = False
        return self.model.set_mode(FlightMode.LOITER, self.clock.monotonic(), self.home.alt)

    def hold_now(self) -> None:
        """Stop our setpoints and switch to hold, as `agent.vehicle.Vehicle.hold_now`: the
        stream is released even with the link cut (nothing is re-sent when it comes back);
        the hold itself needs the link."""
        self.authority.release()
        if self.link_up:
            self._hold_result()


def _replace(snapshot: VehicleSnapshot, **changes: object) -> VehicleSnapshot:
    import dataclasses

    return dataclasses.replace(snapshot, **changes)  # type: ignore[arg-type]


class FleetModel:
    """Every rehearsed vehicle's model, stepped together at `physics_hz` on a node of its own
    (the SITL stub's scheduler; their airframes in one `AirframeSet`, one call of the
    vehicle model a step). Homes are on the ground under each agent's start. With a
    `seed`, each new autopilot link streams its telemetry at a phase of its own, drawn from
    the seed's generator in the order the links are made."""

    def __init__(self, clock: Clock, physics_hz: float = PHYSICS_HZ,
                 seed: int | None = None) -> None:
        self.clock = clock
        self.phases = None if seed is None else np.random.default_rng([seed, TELEMETRY_STREAM])
        self.dt = 1.0 / physics_hz
        self.models: dict[int, FlightModel] = {}
        self.homes: dict[int, GeoPoint] = {}
        self.traffic: RehearsalTraffic | None = None  # the stub's ADSB_VEHICLE reports
        self._joined: tuple[list[int], AirframeSet] | None = None  # (system ids, airframes)

    def add(self, sysid: int, origin: Origin, home_enu: Vec3, params: ParameterTable,
            lag: float) -> FlightModel:
        """A vehicle on the ground at `home_enu` (m, mission ENU; z is ignored: the ground)."""
        lat, lon, alt = (float(c) for c in enu_to_geodetic(
            np.array([home_enu[0], home_enu[1], 0.0]), origin))
        model = FlightModel(params, lag_tau=lag)
        self.models[sysid] = model
        self.homes[sysid] = GeoPoint(lat, lon, alt)
        return model

    def vehicle(self, sysid: int, mission: Mission) -> ModelVehicle:
        """A new autopilot link to vehicle `sysid` for an agent flying `mission`."""
        flight = mission.flight
        phase = 0.0 if self.phases is None else float(self.phases.uniform(0.0, 1.0 / TELEMETRY_HZ))
        return ModelVehicle(sysid, self.models[sysid], self.homes[sysid], mission.origin,
                            Limits(flight.max_accel, flight.max_speed), self.clock,
                            telemetry_phase=phase, traffic=self.traffic,
                            swarm_ids=mission.agent_ids)

    def position_enu(self, sysid: int, origin: Origin) -> Vec3:
        """Where vehicle `sysid` is (m, ENU about the mission `origin`)."""
        n, e, d = (float(c) for c in self.models[sysid].body.position)
        g = ned_to_geodetic(self.homes[sysid], n, e, d)
        return point_to_enu(g.lat, g.lon, g.alt, origin)

    async def run(self) -> None:
        next_due = self.clock.monotonic()
        while True:
            next_due += self.dt
            wait = next_due - self.clock.monotonic()
            await asyncio.sleep(wait if wait > 0.0 else 0.0)
            self.step(self.clock.monotonic())

    def step(self, now: float) -> None:
        """One physics step (`dt` s, ending at `now`) of every vehicle, by system id: each
        `FlightModel.step` as alone, their airframes advanced by one call of the model
        (joined in an `AirframeSet` at the first step; a vehicle added later steps alone)."""
        order = sorted(self.models)
        models = [self.models[sysid] for sysid in order]
        if self._joined is None and models:
            self._joined = (order, AirframeSet([m.body for m in models]))
        if self._joined is None or self._joined[0] != order:
            for model in models:
                model.step(now, self.dt)
            return
        started = [model.start_step(now) for model in models]
        self._joined[1].advance(self.dt)
        for model, start in zip(models, started, strict=True):
            model.end_step(now, self.dt, start)
