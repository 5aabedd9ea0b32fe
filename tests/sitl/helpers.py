"""Test helpers: free port ranges and a small synchronous pymavlink client."""

from __future__ import annotations

import os
import time
from typing import Any

os.environ.setdefault("MAVLINK20", "1")  # before mavutil: speak MAVLink 2 like the stub

from pymavlink import mavutil

from tests.ports import SITL, free_port_block


def free_base_port(count: int) -> int:
    """A base port in 21000-28999 whose agent ports (base+i) and vehicle ports (base+40+i)
    are all free right now; random, so concurrent test runs do not collide."""
    return free_port_block(40 + count, *SITL)


class MavClient:
    """pymavlink on one UDP endpoint: `udpin:` to listen where the vehicle sends (agent
    side), `udpout:` to talk to the vehicle's own port (ground-station side)."""

    def __init__(self, url: str, source_system: int = 245, source_component: int = 190) -> None:
        self.conn: Any = mavutil.mavlink_connection(
            url, source_system=source_system, source_component=source_component,
            dialect="common", autoreconnect=False)

    def close(self) -> None:
        self.conn.close()

    def drain(self) -> None:
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def wait(self, kind: str | list[str], timeout: float = 3.0,
             condition: Any = None) -> Any:
        """The next message of `kind` (that satisfies `condition`), or None on timeout."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=min(left, 0.2))
            if msg is not None and (condition is None or condition(msg)):
                return msg
        return None

    def heartbeat(self, sysid: int = 1, timeout: float = 3.0) -> Any:
        return self.wait("HEARTBEAT", timeout, lambda m: m.get_srcSystem() == sysid)

    def command(self, sysid: int, command: int, *params: float, confirmation: int = 0,
                timeout: float = 2.0, component: int = 1) -> Any:
        """Send COMMAND_LONG and return its COMMAND_ACK (None if none came)."""
        # A socket left unread for seconds is full of old telemetry; the kernel would drop
        # the reply, so empty it first.
        self.drain()
        values = [*params, *([0.0] * (7 - len(params)))]
        self.conn.mav.command_long_send(sysid, component, command, confirmation, *values)
        return self.wait("COMMAND_ACK", timeout,
                         lambda m: m.command == command and m.get_srcSystem() == sysid)

    def set_mode(self, sysid: int, main: int, sub: int = 0) -> Any:
        return self.command(sysid, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1.0, float(main),
                            float(sub))

    def set_param(self, sysid: int, name: str, value: float, kind: int = 9) -> Any:
        self.drain()
        self.conn.mav.param_set_send(sysid, 1, name.encode(), value, kind)
        return self.wait("PARAM_VALUE", 2.0, lambda m: m.param_id == name)

    def read_param(self, sysid: int, name: str) -> Any:
        self.drain()
        self.conn.mav.param_request_read_send(sysid, 1, name.encode(), -1)
        return self.wait("PARAM_VALUE", 2.0, lambda m: m.param_id == name)

    def count(self, kind: str, seconds: float, sysid: int = 1) -> int:
        """How many `kind` messages of `sysid` arrive in `seconds`."""
        n = 0
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=min(left, 0.1))
            if msg is not None and msg.get_srcSystem() == sysid:
                n += 1
        return n
