"""One vehicle's UDP link: its socket, where it sends, and its optional .tlog.

The vehicle binds `bind_host:local_port` (PX4's 14580+i), sends every packet to its
primary destination 127.0.0.1:(14540+i) (the onboard agent listens there), to any
extra outputs (e.g. QGroundControl on 14550), and to every peer that has sent it a
valid MAVLink packet (a ground-station tool talking to 14580+i gets answers).
A .tlog is what MAVProxy and QGroundControl write: per packet an 8-byte big-endian
microsecond UNIX timestamp followed by the raw packet, both directions.
"""

from __future__ import annotations

import socket
import struct
import time
from pathlib import Path

Address = tuple[str, int]
MAX_PEERS = 8  # bounded, so garbage from many sources cannot grow the send list
MAX_DATAGRAM = 65535


class VehicleLink:
    """Non-blocking UDP socket of one vehicle plus its destinations and tlog."""

    def __init__(self, local_port: int, destination: Address,
                 extra_outputs: tuple[Address, ...] = (), bind_host: str = "127.0.0.1",
                 tlog_path: Path | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self.sock.bind((bind_host, local_port))
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self.local_port = local_port
        self.fixed_outputs: tuple[Address, ...] = (destination, *extra_outputs)
        self.peers: list[Address] = []
        self.send_errors = 0
        self._tlog = open(tlog_path, "ab") if tlog_path is not None else None  # noqa: SIM115

    def add_peer(self, address: Address) -> None:
        """Answer `address` from now on (called once it sent valid MAVLink)."""
        if address in self.fixed_outputs or address in self.peers:
            return
        if len(self.peers) >= MAX_PEERS:
            self.peers.pop(0)
        self.peers.append(address)

    def send(self, packet: bytes) -> None:
        for address in (*self.fixed_outputs, *self.peers):
            try:
                self.sock.sendto(packet, address)
            except OSError:
                self.send_errors += 1  # nobody listening, or buffer full: UDP drops it
        self._record(packet)

    def receive(self, max_datagrams: int = 64) -> list[tuple[bytes, Address]]:
        """Every datagram waiting (up to `max_datagrams`), without blocking."""
        datagrams: list[tuple[bytes, Address]] = []
        for _ in range(max_datagrams):
            try:
                data, address = self.sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue  # e.g. ECONNREFUSED reported for an earlier send
            datagrams.append((data, (str(address[0]), int(address[1]))))
        return datagrams

    def record_incoming(self, packet: bytes) -> None:
        self._record(packet)

    def _record(self, packet: bytes) -> None:
        if self._tlog is not None:
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6)) + packet)

    def close(self) -> None:
        self.sock.close()
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None
