"""Fleet I/O with pymavlink: tlog recording, extra outputs (QGroundControl), restart
and port conflicts. Each test runs its own small fleet."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from tests.sitl.helpers import MavClient, free_base_port
from visswarm_fly.sitl import Fleet

pytestmark = pytest.mark.integration
mav = mavutil.mavlink


def test_tlog_is_readable_by_mavutil(tmp_path: Path) -> None:
    base = free_base_port(1)
    with Fleet(count=1, base_port=base, tlog_dir=tmp_path) as fleet:
        client = MavClient(f"udpin:127.0.0.1:{base}")
        try:
            assert client.heartbeat(1) is not None
            assert client.command(1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0).result == 0
            time.sleep(0.5)
        finally:
            client.close()
        assert fleet.vehicles[0].state.armed
    log = mavutil.mavlink_connection(str(tmp_path / "vehicle1.tlog"), dialect="common")
    kinds: dict[str, int] = {}
    incoming = 0
    while (msg := log.recv_match()) is not None:
        kinds[msg.get_type()] = kinds.get(msg.get_type(), 0) + 1
        incoming += msg.get_type() == "COMMAND_LONG"
        assert msg._timestamp > 1.6e9  # tlog timestamps are UNIX seconds
    log.close()
    assert kinds.get("HEARTBEAT", 0) >= 1 and kinds.get("LOCAL_POSITION_NED", 0) >= 10
    assert kinds.get("COMMAND_ACK") == 1 and incoming == 1

def test_extra_output_streams_every_vehicle_to_a_gcs_port() -> None:
    base = free_base_port(2)
    gcs_port = free_base_port(1)
    listener = MavClient(f"udpin:127.0.0.1:{gcs_port}")
    try:
        with Fleet(count=2, base_port=base, outputs=(("127.0.0.1", gcs_port),)):
            assert listener.heartbeat(1) is not None and listener.heartbeat(2) is not None
            # QGroundControl answers to the source port: the vehicle's own.
            ack = listener.command(2, mav.MAV_CMD_REQUEST_MESSAGE, 0.0)
            assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    finally:
        listener.close()

def test_fleet_restarts_and_refuses_a_taken_port() -> None:
    base = free_base_port(1)
    fleet = Fleet(count=1, base_port=base)
    fleet.start()
    try:
        with pytest.raises(OSError):
            Fleet(count=1, base_port=base).start()
    finally:
        fleet.stop()
    assert fleet.vehicles[0].state.sysid == 1  # still readable after stop
    with fleet:  # the same Fleet starts again on the same ports
        client = MavClient(f"udpin:127.0.0.1:{base}")
        try:
            assert client.heartbeat(1) is not None
        finally:
            client.close()


def test_a_failing_vehicle_does_not_stop_the_others() -> None:
    base = free_base_port(2)
    with Fleet(count=2, base_port=base) as fleet:
        broken = fleet.vehicles[0]

        def fault(now: float, dt: float) -> None:  # injected bug in vehicle 1's model
            raise ZeroDivisionError("injected")

        with fleet.lock:
            broken.model.step = fault  # type: ignore[method-assign]
        client = MavClient(f"udpin:127.0.0.1:{base + 1}")
        try:
            assert client.heartbeat(2) is not None
            assert client.count("LOCAL_POSITION_NED", 0.5, 2) >= 10
        finally:
            client.close()
        assert broken.state.stats["tick_error"] > 10


def test_the_gnss_time_follows_the_wall_clock_across_a_pause() -> None:
    """A virtual machine paused for 28 s: its monotonic clock stops, its wall clock does
    not. The stub's GNSS time (SYSTEM_TIME) follows the wall clock, as a receiver's follows
    the world's: otherwise the agents' clocks (the autopilot's) fall behind the ground
    station's and it drops every pose as stale. The pause is a step of the injected wall
    clock; nothing is timed by it."""
    base = free_base_port(1)
    fleet = Fleet(count=1, base_port=base)
    fleet.bind()
    shift = [0.0]
    thread = threading.Thread(target=fleet.run, kwargs={"wall": lambda: time.time() + shift[0]})
    client = MavClient(f"udpin:127.0.0.1:{base}")
    try:
        thread.start()

        def on_wall(msg: Any) -> bool:
            return abs(msg.time_unix_usec / 1e6 - (time.time() + shift[0])) < 1.0

        assert client.wait("SYSTEM_TIME", 10.0, on_wall) is not None
        shift[0] = 28.0
        assert client.wait("SYSTEM_TIME", 10.0, on_wall) is not None
    finally:
        client.close()
        fleet.request_stop()  # the loop runs on this test's thread: end it, then close
        thread.join(10.0)
        fleet.stop()
    assert not thread.is_alive()
