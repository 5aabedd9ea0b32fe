"""Property test: whatever bytes arrive, a vehicle drops what is bad, counts it, never
raises and keeps a finite state (the vehicle is driven directly, no scheduler)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from visswarm_fly.sitl.fleet_config import DEFAULT_ORIGIN
from visswarm_fly.sitl.link import VehicleLink
from visswarm_fly.sitl.vehicle import Vehicle

pytestmark = pytest.mark.integration  # the vehicle owns a real (loopback) socket

SENDER = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
floats = st.floats(allow_nan=True, allow_infinity=True, width=32)


@pytest.fixture(scope="module")
def vehicle() -> Iterator[Vehicle]:
    # Port 0: an ephemeral port; the destination is a port nobody listens on.
    link = VehicleLink(0, ("127.0.0.1", 9), ())
    now = time.monotonic()
    made = Vehicle(1, DEFAULT_ORIGIN, link, now, time.time())
    made.model.arm(now)
    made.model.set_state((0.0, 0.0, -10.0))
    yield made
    link.close()


def _valid_packets(fields: list[float], command: int, mask: int) -> list[bytes]:
    f = [*fields, *([0.0] * 11)][:11]
    return [
        SENDER.command_long_encode(1, 1, command, 0, *f[:7]).pack(SENDER),
        SENDER.set_position_target_local_ned_encode(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, *f[:11]).pack(SENDER),
        SENDER.param_set_encode(1, 1, b"MPC_XY_VEL_MAX", f[0], 9).pack(SENDER),
        SENDER.command_int_encode(1, 1, 0, command, 0, 0, *f[:4], 0, 0, f[4]).pack(SENDER),
    ]


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=300), fields=st.lists(floats, max_size=11),
       command=st.sampled_from([400, 22, 21, 20, 176, 192, 511, 512, 520, 410, 4242]),
       mask=st.integers(0, 0xFFFF), cut=st.integers(0, 80), flip=st.integers(0, 79))
def test_any_input_is_survived(vehicle: Vehicle, data: bytes, fields: list[float],
                               command: int, mask: int, cut: int, flip: int) -> None:
    address = ("127.0.0.1", 40000)
    for packet in _valid_packets(fields, command, mask):
        damaged = bytearray(packet)
        damaged[flip % len(damaged)] ^= 0x5A
        for datagram in (packet, packet[:cut], bytes(damaged), data + packet, data):
            vehicle.receive(datagram, address, time.monotonic())
    vehicle.step(time.monotonic())
    body = vehicle.model.body
    assert all(math.isfinite(x) for x in (*body.position, *body.velocity, body.yaw))
    assert all(math.isfinite(vehicle.params[name]) for name in vehicle.params.names())
    assert vehicle.stats["handler_error"] == 0
