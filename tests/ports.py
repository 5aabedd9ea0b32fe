"""Free TCP/UDP port blocks on loopback for tests and benches (randomised, checked free).

Each test package uses its own range so that concurrent runs (the two lanes of `make test`)
never collide, and every range lies below Linux's ephemeral ports (32768-60999): there, an
outgoing connection's local port could take a test's port between the check and the bind.
"""

from __future__ import annotations

from visswarm_fly.launch import ports as launch_ports

DASHBOARD_FLIGHT = (1100, 1999)  # the live dashboard's flight (tests/dashboard/test_live.py)
SECURITY = (2000, 2999)
FLOOD = (3000, 3499)  # tests/security/test_flood.py
SECURED_FLIGHTS = (3500, 4999)  # the attack and revocation flights (tests/security, lane D)
DASHBOARD = (5000, 5999)
DEFAULT = (6000, 9999)  # ground
FAULTS = (10000, 16999)  # launch
FADAR = (17000, 17999)
PARITY = (18000, 20999)
SITL = (21000, 21999)  # below the demo's own range (launch.ports.PORT_RANGE)
AGENT = (29000, 32699)  # agent, cli


def free_port_block(count: int, low: int = DEFAULT[0], high: int = DEFAULT[1]) -> int:
    """A base port B with B..B+count-1 all free right now (TCP and UDP) on loopback."""
    return launch_ports.free_port_block(count, low, high)
