"""Free TCP/UDP port blocks on loopback for tests and benches (randomised, checked free).

Each test package uses its own range so that concurrent runs never collide:
faults 10000-17999, sitl 21000-28999, agent 31000-38999, fadar/ground 41000-48999, security
51000-54999 (faults and sitl lie below Linux's ephemeral ports, 32768-60999; the others do not
yet, and an outgoing connection can take one of their ports between the check and the bind).
"""

from __future__ import annotations

import random
import socket


def _free(port: int) -> bool:
    for kind in (socket.SOCK_STREAM, socket.SOCK_DGRAM):
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def free_port_block(count: int, low: int = 41000, high: int = 48999) -> int:
    """A base port B with B..B+count-1 all free right now (TCP and UDP) on loopback."""
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(low, high - count)
        if all(_free(base + k) for k in range(count)):
            return base
    raise RuntimeError("no free port block")
