"""The stub against MAVSDK 4 (native binding, asyncio API): a whole flight, and five
vehicles with five MAVSDK instances at once."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator, Iterator
from contextlib import asynccontextmanager

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, System
from mavsdk.asyncio.plugins.action.action import ActionAsync
from mavsdk.asyncio.plugins.offboard.offboard import AccelerationNed, OffboardAsync
from mavsdk.asyncio.plugins.param.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry.telemetry import FlightMode, TelemetryAsync

from tests.sitl.helpers import free_base_port
from visswarm_fly.sitl import Fleet, geodetic_to_ned
from visswarm_fly.sitl import FlightMode as StubMode
from visswarm_fly.sitl.fleet_config import DEFAULT_ORIGIN
from visswarm_fly.sitl.geodesy import GeoPoint

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]
LAG = 0.1


@pytest.fixture(scope="module")
def fleet() -> Iterator[Fleet]:
    with Fleet(count=6, base_port=free_base_port(6)) as running:
        yield running


class Drone:
    """One MAVSDK instance connected to one stub vehicle."""

    def __init__(self, system: System) -> None:
        self.system = system
        self.telemetry = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.offboard = OffboardAsync(system)
        self.param = ParamAsync(system)


@asynccontextmanager
async def connect(port: int) -> AsyncIterator[Drone]:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "no autopilot discovered"
        yield Drone(system)


async def first(stream: AsyncIterator, condition, timeout: float):  # type: ignore[no-untyped-def]
    """The first item of `stream` that satisfies `condition`, within `timeout` s."""

    async def scan():  # type: ignore[no-untyped-def]
        async for item in stream:
            if condition(item):
                return item
        return None

    return await asyncio.wait_for(scan(), timeout)


async def healthy(drone: Drone) -> None:
    health = await first(drone.telemetry.subscribe_health(),
                         lambda h: h.is_global_position_ok and h.is_home_position_ok, 10.0)
    assert health.is_local_position_ok and health.is_armable
    assert health.is_gyrometer_calibration_ok and health.is_accelerometer_calibration_ok


async def take_off(drone: Drone, height: float) -> None:
    await drone.action.arm()
    await drone.action.takeoff()
    await first(drone.telemetry.subscribe_position(),
                lambda p: p.relative_altitude_m > height - 0.2, 15.0)
    await first(drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 5.0)


async def land_and_disarm(drone: Drone) -> None:
    await drone.action.land()
    await first(drone.telemetry.subscribe_in_air(), lambda in_air: not in_air, 20.0)
    await first(drone.telemetry.subscribe_armed(), lambda armed: not armed, 5.0)


@pytest.mark.asyncio
async def test_mavsdk_flight_with_acceleration_offboard(fleet: Fleet) -> None:
    vehicle = fleet.vehicles[0]
    async with connect(fleet.config.base_port) as drone:
        await healthy(drone)
        await drone.param.set_param_float("COM_DISARM_LAND", 0.5)
        assert await drone.param.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(2.5)
        assert await drone.param.get_param_int("COM_OBL_RC_ACT") == 0
        await take_off(drone, 2.5)
        assert await drone.telemetry.armed()
        home = await drone.telemetry.home()
        assert home.latitude_deg == pytest.approx(DEFAULT_ORIGIN.lat, abs=1e-7)

        await drone.offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
        await drone.offboard.start()
        assert await drone.offboard.is_active()
        await first(drone.telemetry.subscribe_flight_mode(),
                    lambda m: m == FlightMode.OFFBOARD, 3.0)
        start = await drone.telemetry.position_velocity_ned()
        began = time.monotonic()
        await drone.offboard.set_acceleration_ned(AccelerationNed(1.0, 0.0, 0.0))
        await asyncio.sleep(2.0 - (time.monotonic() - began))
        await drone.offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
        pushed = time.monotonic() - began  # how long 1 m/s^2 was commanded
        await asyncio.sleep(0.6)  # > 5 lag time constants: the velocity has settled
        settled = time.monotonic() - began
        now = await drone.telemetry.position_velocity_ned()
        dv = now.velocity.north_m_s - start.velocity.north_m_s
        dx = now.position.north_m - start.position.north_m
        # A lagged constant acceleration a for T s: v = a T once settled, and the
        # displacement trails the unlagged one by tau: x = a T^2 / 2 + a T (t - T - tau).
        assert dv == pytest.approx(pushed, abs=0.15)
        expected_dx = pushed**2 / 2 + pushed * (settled - pushed - LAG)
        assert dx == pytest.approx(expected_dx, abs=0.3)
        assert abs(now.position.east_m - start.position.east_m) < 0.05
        euler = await drone.telemetry.attitude_euler()
        assert abs(euler.pitch_deg) < 1.0  # no acceleration any more: level

        await drone.action.hold()
        await first(drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 3.0)
        await first(drone.telemetry.subscribe_velocity_ned(),
                    lambda v: math.hypot(v.north_m_s, v.east_m_s) < 0.3, 8.0)
        assert vehicle.state.mode is StubMode.LOITER
        await land_and_disarm(drone)
        assert vehicle.state.landed and not vehicle.state.armed


@pytest.mark.asyncio
async def test_five_vehicles_five_mavsdk_instances(fleet: Fleet) -> None:
    indices = [1, 2, 3, 4, 5]
    for index in indices:
        fleet.vehicles[index].set_param("COM_DISARM_LAND", 0.5)
        fleet.vehicles[index].set_param("MIS_TAKEOFF_ALT", 1.5)

    async def fly(index: int) -> tuple[int, GeoPoint]:
        async with connect(fleet.config.base_port + index) as drone:
            await healthy(drone)
            await take_off(drone, 1.5)
            position = await drone.telemetry.position()
            await land_and_disarm(drone)
            return await drone.system.get_system_id(), GeoPoint(
                position.latitude_deg, position.longitude_deg, position.absolute_altitude_m)

    results = await asyncio.gather(*(fly(index) for index in indices))
    assert [sysid for sysid, _ in results] == [index + 1 for index in indices]
    for index, (_, position) in zip(indices, results, strict=True):
        north, east, down = geodetic_to_ned(DEFAULT_ORIGIN, position)
        assert north == pytest.approx(0.0, abs=0.1)
        assert east == pytest.approx(6.0 * index, abs=0.1)  # homes 6 m apart along east
        assert -down == pytest.approx(1.5, abs=0.3)
        assert not fleet.vehicles[index].state.armed
