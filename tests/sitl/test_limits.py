"""Bounds of the SITL stub: vehicle counts that fit the port layout and the system ids,
a takeoff ceiling, and drop counters that stay bounded whatever ids arrive."""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.errors import InputError
from visswarm_fly.sitl.fleet import Fleet
from visswarm_fly.sitl.fleet_config import (
    DEFAULT_ORIGIN,
    MAX_VEHICLES,
    FleetConfig,
    load_fleet_file,
)
from visswarm_fly.sitl.link import VehicleLink
from visswarm_fly.sitl.vehicle import MAX_DROP_DETAILS, Vehicle

pytestmark = pytest.mark.integration  # the vehicle owns a real (loopback) socket

SENDER = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)


@pytest.fixture
def vehicle() -> Iterator[Vehicle]:
    link = VehicleLink(0, ("127.0.0.1", 9), ())
    now = time.monotonic()
    made = Vehicle(1, DEFAULT_ORIGIN, link, now, time.time())
    yield made
    link.close()


def _command(vehicle: Vehicle, command: int, *params: float) -> None:
    values = [*params, *([0.0] * (7 - len(params)))]
    packet = SENDER.command_long_encode(1, 1, command, 0, *values).pack(SENDER)
    vehicle.receive(packet, ("127.0.0.1", 40000), time.monotonic())


def _capture_acks(vehicle: Vehicle) -> list[tuple[int, int]]:
    acks: list[tuple[int, int]] = []
    send = vehicle.send

    def recording(msg: mavlink.MAVLink_message) -> None:
        if msg.get_type() == "COMMAND_ACK":
            acks.append((int(msg.command), int(msg.result)))
        send(msg)

    vehicle.send = recording  # type: ignore[method-assign]
    return acks


def test_takeoff_above_the_ceiling_is_denied(vehicle: Vehicle) -> None:
    acks = _capture_acks(vehicle)
    now = time.monotonic()
    assert vehicle.model.arm(now) == mavlink.MAV_RESULT_ACCEPTED
    home = vehicle.home.alt
    _command(vehicle, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), float("nan"),
             float("nan"), home + 638_000.0)
    assert acks[-1] == (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_RESULT_DENIED)
    ceiling = vehicle.params["GF_MAX_VER_DIST"]
    _command(vehicle, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), float("nan"),
             float("nan"), home + ceiling - 1.0)
    assert acks[-1] == (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_RESULT_ACCEPTED)


def test_unknown_ids_keep_the_counters_bounded(vehicle: Vehicle,
                                               caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="visswarm_fly.sitl"):
        for command in range(1000, 1600):  # 600 command ids the stub does not support
            _command(vehicle, command)
        # Messages the stub has no handler for, many different types.
        for k in range(50):
            packet = SENDER.debug_encode(k, k, float(k)).pack(SENDER)
            vehicle.receive(packet, ("127.0.0.1", 40000), time.monotonic())
            packet = SENDER.named_value_int_encode(k, b"x", k).pack(SENDER)
            vehicle.receive(packet, ("127.0.0.1", 40000), time.monotonic())
    assert vehicle.stats["command_unsupported"] == 600
    assert vehicle.stats["unhandled_message"] == 100
    assert len(vehicle.stats) < 20  # one counter per kind, not per id
    details = vehicle.drop_details["command_unsupported"]
    assert len(details) <= MAX_DROP_DETAILS + 1 and details["other"] == 600 - MAX_DROP_DETAILS
    assert len(vehicle.commands.handled) == 0
    assert len(caplog.records) <= 2  # the first of each kind only


@pytest.mark.parametrize(("count", "message"), [
    (MAX_VEHICLES + 1, "would send into vehicle 1's port"),
    (256, "the port layout holds"),
    (0, "the port layout holds"),
])
def test_counts_beyond_the_port_layout_are_refused(count: int, message: str) -> None:
    problem = FleetConfig(count=count).layout_problem()
    assert problem is not None and message in problem
    with pytest.raises(ValueError, match="port layout"):
        Fleet(count=count)


def test_fleet_file_counts_and_homes_are_bounded(tmp_path: Path) -> None:
    path = tmp_path / "fleet.yaml"
    path.write_text("count: 41\n")
    with pytest.raises(InputError, match="count: must be <= 40"):
        load_fleet_file(path)
    homes = "".join(f"  - {{north: 0, east: {6 * k}}}\n" for k in range(41))
    path.write_text("homes:\n" + homes)
    with pytest.raises(InputError, match="at most 40 homes"):
        load_fleet_file(path)
    path.write_text("count: 39\nbase_port: 1\n")
    with pytest.raises(InputError, match="base_port: unknown key"):
        load_fleet_file(path)
    assert FleetConfig(count=40, base_port=65535 - 79).layout_problem() is None
    assert FleetConfig(count=40, base_port=65535 - 78).layout_problem() is not None
