"""Free ports on loopback for real processes, and the loopback layout's arguments.

Every range lies below the ephemeral ports of Linux (32768-60999) and Windows
(49152-65535): an outgoing connection's local port cannot take one of ours between the
free-port check and the bind. MAVLink: SITL vehicle i sends to 127.0.0.1:M+i and listens on
M+`SITL_LISTEN_OFFSET`+i; Zenoh: the loopback layout of `fadar.session` (ground station Z,
agent k Z+k).
"""

from __future__ import annotations

import random
import socket
from pathlib import Path

from visswarm_fly.fadar.session import loopback_settings

SITL_LISTEN_OFFSET = 40  # the SITL fleet's vehicle i listens on base + 40 + i
PORT_RANGE = (22000, 28999)  # the demo's ports when 14540 is taken, and its Zenoh ports


def _free(port: int, kind: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1" if kind == socket.SOCK_STREAM else "0.0.0.0", port))
        except OSError:
            return False
    return True


def _block_free(ports: list[int], kind: int) -> bool:
    return all(_free(p, kind) for p in ports)


def mavlink_base(agents: int, preferred: int = 14540) -> int:
    """A base port whose vehicle ports (base+i and base+40+i) are all free UDP ports."""

    def ports(base: int) -> list[int]:
        return [base + i for i in range(agents)] + [
            base + SITL_LISTEN_OFFSET + i for i in range(agents)
        ]

    if _block_free(ports(preferred), socket.SOCK_DGRAM):
        return preferred
    for _ in range(200):
        base = random.randrange(PORT_RANGE[0], PORT_RANGE[1] - SITL_LISTEN_OFFSET - agents)
        if _block_free(ports(base), socket.SOCK_DGRAM):
            return base
    raise RuntimeError("no free UDP ports for the SITL fleet")


def zenoh_base(count: int, avoid: range) -> int:
    """A base port with count free TCP ports, clear of the MAVLink ports `avoid`."""
    for _ in range(200):
        base = random.randrange(PORT_RANGE[0], PORT_RANGE[1] - count)
        if any(p in avoid for p in range(base, base + count)):
            continue
        if _block_free(list(range(base, base + count)), socket.SOCK_STREAM):
            return base
    raise RuntimeError("no free TCP ports for Zenoh")


def zenoh_args(base: int, me: int, agents: int, keys: Path | None = None) -> list[str]:
    """A node's Zenoh arguments in the loopback layout; with `keys`, `--keys` and tls/
    endpoints, else `--insecure` and tcp/."""
    settings = loopback_settings(base, me, agents)
    proto = "tls/" if keys is not None else "tcp/"

    def ep(endpoint: str) -> str:
        return proto + endpoint.partition("/")[2]

    args = [arg for e in settings.listen for arg in ("--zenoh-listen", ep(e))]
    args += [arg for e in settings.connect for arg in ("--zenoh-connect", ep(e))]
    return args + (["--keys", str(keys)] if keys is not None else ["--insecure"])


def _free_both(port: int) -> bool:
    return _free(port, socket.SOCK_STREAM) and _free(port, socket.SOCK_DGRAM)


def free_port_block(count: int, low: int = PORT_RANGE[0], high: int = PORT_RANGE[1]) -> int:
    """A base port B with B..B+count-1 all free right now (TCP and UDP) on loopback,
    drawn at random in [low, high)."""
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(low, high - count)
        if all(_free_both(base + k) for k in range(count)):
            return base
    raise RuntimeError("no free port block")
