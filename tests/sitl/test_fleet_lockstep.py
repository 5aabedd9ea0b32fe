"""The fleet's scheduler in lockstep: a clock of the test's own drives `Fleet.serve`.

Under load the SITL process runs late. Were it to run the physics ticks it had missed
BEFORE reading its sockets, setpoints that had arrived in time would not be seen for as
long as the process was late, and the offboard-loss failsafe (COM_OF_LOSS_T 0.5 s) would
fire for every vehicle at once. Here the process is "0.8 s late" exactly (the clock
jumps, setpoints wait in the real UDP sockets) and nothing is timed by the wall clock.
"""

from __future__ import annotations

import select
import socket
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.sitl.helpers import free_base_port
from visswarm_fly.sitl import Fleet, FlightMode
from visswarm_fly.sitl.fleet import MAX_CATCH_UP_S

DT = 0.01  # s, the fleet's physics tick (100 Hz)
SETPOINT_PERIOD = 0.1  # s, the agents' setpoint stream (10 Hz here)
LOSS_T = 0.5  # s, COM_OF_LOSS_T: offboard is lost after this long without a setpoint
VELOCITY_ONLY = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


class Agents:
    """The agents' side: one UDP socket putting SET_POSITION_TARGET_LOCAL_NED to vehicles."""

    def __init__(self, fleet: Fleet) -> None:
        self.fleet = fleet
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.mav = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)

    def setpoint(self, index: int) -> None:
        """One hover setpoint (velocity 0) to vehicle `index`; returns once it is waiting
        in the vehicle's socket (no race with the next `serve`)."""
        msg = self.mav.set_position_target_local_ned_encode(
            0, index + 1, 1, mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        )
        self.sock.sendto(msg.pack(self.mav), ("127.0.0.1", self.fleet.config.listen_port(index)))
        readable, _, _ = select.select([self.fleet.vehicles[index].link.sock], [], [], 5.0)
        assert readable, "a setpoint sent on loopback did not arrive within 5 s"

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def flying() -> Iterator[tuple[Fleet, Agents, list[float]]]:
    """3 vehicles (COM_OF_LOSS_T 0.5 s) at 10 m in OFFBOARD, hovering on a 10 Hz
    setpoint stream for 1 s; yields the fleet, the agents and the clock ([now], s
    monotonic)."""
    fleet = Fleet(count=3, base_port=free_base_port(3), params=(("COM_OF_LOSS_T", LOSS_T),))
    fleet.bind()
    agents = Agents(fleet)
    try:
        clock = [fleet.vehicles[0].boot_time]
        for vehicle in fleet.vehicles:
            vehicle.place((0.0, 0.0, -10.0))
            assert vehicle.model.arm(clock[0]) == mavlink.MAV_RESULT_ACCEPTED
        for tick in range(100):
            if tick % 10 == 0:
                for index in range(3):
                    agents.setpoint(index)
            fleet.serve(clock[0])
            if tick == 0:
                for vehicle in fleet.vehicles:
                    home = vehicle.home.alt
                    assert vehicle.model.set_mode(FlightMode.OFFBOARD, clock[0], home) == 0
            clock[0] += DT
        assert [v.snapshot().mode for v in fleet.vehicles] == [FlightMode.OFFBOARD] * 3
        yield fleet, agents, clock
    finally:
        agents.close()
        fleet.stop()


def _stall(fleet: Fleet, agents: Agents, clock: list[float], seconds: float,
           streaming: tuple[int, ...]) -> None:
    """The fleet's process is `seconds` late: the `streaming` vehicles' setpoints keep
    arriving (they wait in the sockets), then the fleet runs again at the new time."""
    for _ in range(round(seconds / SETPOINT_PERIOD)):
        for index in streaming:
            agents.setpoint(index)
    clock[0] += seconds
    fleet.serve(clock[0])


def test_setpoints_that_arrived_while_the_fleet_was_late_keep_offboard(
    flying: tuple[Fleet, Agents, list[float]],
) -> None:
    fleet, agents, clock = flying
    ticks = fleet.ticks
    _stall(fleet, agents, clock, 0.8, streaming=(0, 1, 2))
    assert [v.snapshot().mode for v in fleet.vehicles] == [FlightMode.OFFBOARD] * 3
    assert [v.snapshot().events.get("offboard_lost", 0) for v in fleet.vehicles] == [0, 0, 0]
    assert fleet.ticks - ticks >= 79  # the physics kept time: the lost 0.8 s was caught up
    assert fleet.overruns == 0


def test_a_vehicle_whose_setpoints_stopped_still_loses_offboard(
    flying: tuple[Fleet, Agents, list[float]],
) -> None:
    fleet, agents, clock = flying
    _stall(fleet, agents, clock, 0.8, streaming=(0, 1))  # vehicle 3's agent went quiet
    modes = [v.snapshot().mode for v in fleet.vehicles]
    assert modes[:2] == [FlightMode.OFFBOARD] * 2 and modes[2] is not FlightMode.OFFBOARD
    assert fleet.vehicles[2].snapshot().events.get("offboard_lost") == 1


def test_further_behind_than_the_catch_up_bound_the_lost_time_is_skipped(
    flying: tuple[Fleet, Agents, list[float]],
) -> None:
    fleet, agents, clock = flying
    ticks = fleet.ticks
    _stall(fleet, agents, clock, 3.0, streaming=(0, 1, 2))
    assert fleet.overruns == 1 and fleet.skipped_seconds == pytest.approx(3.0, abs=2 * DT)
    assert fleet.ticks - ticks <= 2  # no 300 ticks of catch-up in one go
    assert MAX_CATCH_UP_S < 3.0
    assert [v.snapshot().mode for v in fleet.vehicles] == [FlightMode.OFFBOARD] * 3
