"""A test network of Linux network namespaces: one namespace a host, one bridge between them.

    with TestNetwork(["ground", "agent-1", "agent-2"]) as net:
        net.address("agent-1")           # "10.77.0.11"
        net.command("agent-1", [...])    # ["ip", "netns", "exec", NS, ...]

Layout (the project's own test addresses, never loopback between hosts):

    namespace <tag>-hub   bridge br0 (no address): the "switch" / the Wi-Fi access point
    namespace <tag>-h<i>  eth0 = 10.77.0.<10 + i>/24, veth to br0 in the hub; lo up

Host 0 gets 10.77.0.10, host 1 10.77.0.11, ...: the ground station first, then agent k
as host k gives agent k 10.77.0.1k. The bridge lives in a namespace of its own, so
nothing is added to the root namespace (no route, no address) and parallel runs with
the same addresses cannot collide; `<tag>` carries the pid, so their names do not
either. `close()` kills whatever still runs in the namespaces and deletes them (their
veths go with them); it is idempotent and runs on any error in `__init__`.

`unavailable()` says why namespaces cannot be made here (not root, no `ip`), or None.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Sequence

SUBNET = "10.77.0"
FIRST_HOST = 10


def unavailable() -> str | None:
    """Why this machine cannot create network namespaces for the test (None: it can)."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2) on this machine"
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    probe = f"vsprobe{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"ip netns add failed: {made.stderr.strip()[:200]}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")


class TestNetwork:
    """Hosts on one bridge, each in its own network namespace (see the module docstring)."""

    __test__ = False  # not a pytest test class

    def __init__(self, hosts: Sequence[str], tag: str | None = None) -> None:
        self.tag = tag or f"vs{os.getpid()}"
        self.hosts = list(hosts)
        self.hub = f"{self.tag}-hub"
        self.namespaces: list[str] = []
        try:
            self._add(self.hub)
            _ip("-n", self.hub, "link", "add", "br0", "type", "bridge")
            _ip("-n", self.hub, "link", "set", "br0", "up")
            for i, host in enumerate(self.hosts):
                ns = self.namespace(host)
                self._add(ns)
                port = f"p{i}"
                _ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", port,
                    "netns", self.hub)
                _ip("-n", self.hub, "link", "set", port, "master", "br0", "up")
                _ip("-n", ns, "addr", "add", f"{self.address(host)}/24", "dev", "eth0")
                _ip("-n", ns, "link", "set", "eth0", "up")
                _ip("-n", ns, "link", "set", "lo", "up")
        except BaseException:
            self.close()
            raise

    def _add(self, ns: str) -> None:
        _ip("netns", "add", ns)
        self.namespaces.append(ns)

    def namespace(self, host: str) -> str:
        return f"{self.tag}-h{self.hosts.index(host)}"

    def address(self, host: str) -> str:
        return f"{SUBNET}.{FIRST_HOST + self.hosts.index(host)}"

    def command(self, host: str, argv: Sequence[str]) -> list[str]:
        """`argv` run inside `host`'s namespace (`ip netns exec` execs it: same pid)."""
        return ["ip", "netns", "exec", self.namespace(host), *argv]

    def pids(self, ns: str) -> list[int]:
        done = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True)
        return [int(p) for p in done.stdout.split() if p.isdigit()]

    def close(self) -> None:
        """Kill what still runs in the namespaces (started by the test), delete them."""
        for ns in self.namespaces:
            for pid in self.pids(ns):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 5.0
        while any(self.pids(ns) for ns in self.namespaces) and time.monotonic() < deadline:
            time.sleep(0.1)
        for ns in reversed(self.namespaces):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self.namespaces.clear()

    def __enter__(self) -> TestNetwork:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
