"""The fault relays themselves: bytes pass, a cut cuts and heals, delay is roughly applied."""

from __future__ import annotations

import socket
import time

import pytest

from tests.ports import FAULTS, free_port_block
from visswarm_fly.launch.relays import TcpRelay, UdpRelay

RANGE = FAULTS
# real sockets and the relays' own threads on the wall clock
pytestmark = pytest.mark.integration


def _echo_server(port: int) -> socket.socket:
    server = socket.socket()
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", port))
    server.listen(8)
    server.settimeout(5.0)
    return server


def _round_trip(client: socket.socket, server_side: socket.socket, payload: bytes) -> float:
    start = time.monotonic()
    client.sendall(payload)
    got = b""
    while len(got) < len(payload):
        got += server_side.recv(65536)
    assert got == payload
    return time.monotonic() - start


def test_tcp_bytes_pass_both_ways() -> None:
    base = free_port_block(2, *RANGE)
    server = _echo_server(base + 1)
    with TcpRelay({base: base + 1}) as relay:
        client = socket.create_connection(("127.0.0.1", base), timeout=5.0)
        inner, _ = server.accept()
        inner.settimeout(5.0)
        client.settimeout(5.0)
        big = bytes(range(256)) * 4000  # 1 MB: more than one chunk
        _round_trip(client, inner, big)
        _round_trip(inner, client, b"answer")
        assert relay.stats.connections == 1 and relay.stats.forwarded >= len(big) + 6
        client.close()
        inner.close()
    server.close()


def test_tcp_cut_aborts_refuses_then_heals() -> None:
    base = free_port_block(2, *RANGE)
    server = _echo_server(base + 1)
    with TcpRelay({base: base + 1}) as relay:
        client = socket.create_connection(("127.0.0.1", base), timeout=5.0)
        inner, _ = server.accept()
        client.settimeout(5.0)
        relay.cut(1.0)
        # The established connection dies (EOF or reset) ...
        with pytest.raises(OSError):
            for _ in range(50):
                if client.recv(10) == b"":
                    raise ConnectionResetError("eof")
        # ... and a new one is closed at once while cut.
        again = socket.create_connection(("127.0.0.1", base), timeout=5.0)
        again.settimeout(5.0)
        with pytest.raises(OSError):
            if again.recv(10) == b"":
                raise ConnectionResetError("eof")
        assert relay.is_cut and relay.stats.refused >= 1
        time.sleep(1.5)
        assert not relay.is_cut
        healed = socket.create_connection(("127.0.0.1", base), timeout=5.0)
        healed.settimeout(5.0)
        inner2, _ = server.accept()
        inner2.settimeout(5.0)
        _round_trip(healed, inner2, b"back again")
        for s in (client, inner, again, healed, inner2):
            s.close()
    server.close()


def test_tcp_delay_roughly_applied() -> None:
    base = free_port_block(2, *RANGE)
    server = _echo_server(base + 1)
    with TcpRelay({base: base + 1}) as relay:
        client = socket.create_connection(("127.0.0.1", base), timeout=5.0)
        inner, _ = server.accept()
        inner.settimeout(5.0)
        relay.impair(delay=0.3)
        took = _round_trip(client, inner, b"late")
        assert 0.25 <= took <= 3.0, took  # generous: a busy machine only adds
        relay.impair(delay=0.0, loss=1.0, stall=0.4)
        took = _round_trip(client, inner, b"stalled")
        assert 0.35 <= took <= 3.0 and relay.stats.stalled >= 1, took
        relay.impair()
        client.close()
        inner.close()
    server.close()


def test_udp_relays_both_ways_and_drops_for_a_while() -> None:
    base = free_port_block(3, *RANGE)
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", base))
    agent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    agent.bind(("127.0.0.1", base + 2))
    for s in (vehicle, agent):
        s.settimeout(2.0)
    with UdpRelay(base + 1, base + 2) as relay:
        vehicle.sendto(b"telemetry", ("127.0.0.1", base + 1))
        data, via = agent.recvfrom(100)
        assert data == b"telemetry" and via == ("127.0.0.1", base + 1)
        agent.sendto(b"command", via)
        assert vehicle.recvfrom(100)[0] == b"command"
        relay.drop(0.8)
        vehicle.sendto(b"lost", ("127.0.0.1", base + 1))
        agent.settimeout(0.3)
        with pytest.raises(TimeoutError):
            agent.recvfrom(100)
        time.sleep(0.8)
        vehicle.sendto(b"again", ("127.0.0.1", base + 1))
        agent.settimeout(2.0)
        assert agent.recvfrom(100)[0] == b"again"
        assert relay.stats.dropped == 1 and relay.stats.forwarded == 3
    vehicle.close()
    agent.close()
