"""Multi-host, for real: every vehicle + agent in its own Linux network namespace, the
ground station in another, one bridge between them (tests/net/netns.py), and the demo
mission's swarm flown over those interfaces (a short flight: hold, 10 m north, land),
secured (TLS with mutual authentication, access control, signed messages: a key directory
whose certificates name the hosts' addresses).

    host (namespace)   address      runs
    ground             10.77.0.10   mission run   listens tls/10.77.0.10:7447
    agent-k            10.77.0.1k   sitl + agent  listens tls/10.77.0.1k:7447

Every node connects to every other node's address explicitly (no scouting); the SITL
stub's MAVLink stays inside each vehicle's namespace on its loopback, like a companion
computer's serial/UDP link to its autopilot. The SITL's vehicle i has system id i+1, so
agent k's namespace runs `sitl --count k` and its agent flies the last one (the others
idle there). Three agents (the demo mission scaled by `visswarm-fly demo`'s rule).

Skips (with the reason) only where network namespaces cannot be made: not root, no `ip`.
"""

from __future__ import annotations

import datetime as dt
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from tests.net.netns import TestNetwork, unavailable
from visswarm_fly.demo.orchestra import verdict
from visswarm_fly.demo.scaled import default_demo_mission, scaled_mission_text
from visswarm_fly.launch.local_flight import warm_up
from visswarm_fly.launch.processes import Child, ProcessGroup, _die_with_parent
from visswarm_fly.security.keydir import init_keydir

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(600)]

AGENTS = 3
ZENOH_PORT = 7447  # every host's own address, so the same port everywhere (like real drones)
MAVLINK_BASE = 14540  # inside each vehicle's namespace
SWARM = "multihost"
HOSTS = ["ground", *(f"agent-{k}" for k in range(1, AGENTS + 1))]


@pytest.fixture
def network() -> Iterator[TestNetwork]:
    reason = unavailable()
    if reason is not None:
        print(f"multi-host test skipped: {reason}")
        pytest.skip(reason)
    net = TestNetwork(HOSTS)
    try:
        yield net
    finally:
        net.close()


def _start(group: ProcessGroup, net: TestNetwork, host: str, name: str,
           argv: list[str]) -> Child:
    """`visswarm-fly argv...` inside `host`'s namespace, its output in `<name>.log`."""
    log = open(group.log_dir / f"{name}.log", "wb")  # noqa: SIM115 (closed by group.stop)
    command = net.command(host, [sys.executable, "-m", "visswarm_fly.cli", *argv])
    log.write((" ".join(command) + "\n").encode())
    log.flush()
    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log,
                               stderr=subprocess.STDOUT, start_new_session=True,
                               preexec_fn=_die_with_parent)
    child = Child(name, process, log)
    group.children.append(child)
    return child


def _zenoh_args(net: TestNetwork, me: str, keys: Path) -> list[str]:
    """`me`'s Zenoh arguments, with its own key directory exported from the master `keys`."""
    from visswarm_fly.security.node import export_node

    own = export_node(keys, me, keys.parent / "node-keys" / me).path
    args = ["--keys", str(own), "--zenoh-listen", f"tls/{net.address(me)}:{ZENOH_PORT}"]
    for host in HOSTS:
        if host != me:
            args += ["--zenoh-connect", f"tls/{net.address(host)}:{ZENOH_PORT}"]
    return args


def test_demo_mission_flies_across_network_namespaces(network: TestNetwork,
                                                      tmp_path: Path) -> None:
    # the Numba cache, so that no agent stalls at swarm on
    warm_up(tmp_path / "warm-up", yaml.safe_load(default_demo_mission().read_text()))
    keys = tmp_path / "keys"
    addresses = [network.address(h) for h in HOSTS]
    init_keydir(keys, range(1, AGENTS + 1), addresses, dt.datetime.now(dt.UTC), 1)
    mission = tmp_path / "mission.yaml"
    data = yaml.safe_load(scaled_mission_text(default_demo_mission(), AGENTS))
    # The demo's vehicles, gains and limits, a short flight: the network is the subject.
    data["steps"] = [
        {"at": 0.0, "name": "hold the row", "target": {"agents": "all", "position": "here"}},
        {"at": 3.0, "name": "north", "target": {"agents": "all", "position": [6.0, 10.0, 10.0]}},
        {"until": {"com_within": 2.0, "speed_below": 0.5, "timeout": 30.0}, "name": "land",
         "land": {"agents": "all"}},
    ]
    mission.write_text(yaml.safe_dump(data), encoding="utf-8")
    out = tmp_path / "run"
    group = ProcessGroup(tmp_path / "logs")
    try:
        for k in range(1, AGENTS + 1):
            host = f"agent-{k}"
            _start(group, network, host, f"sitl-{k}",
                   ["sitl", "--count", str(k), "--base-port", str(MAVLINK_BASE)])
            _start(group, network, host, host, [
                "agent", "--id", str(k), "--connect", f"udpin://127.0.0.1:{MAVLINK_BASE + k - 1}",
                "--swarm", SWARM, "--log-dir", str(tmp_path / "logs" / host),
                *_zenoh_args(network, host, keys)])
        ground = _start(group, network, "ground", "ground", [
            "mission", "run", str(mission), "--out", str(out), "--swarm", SWARM,
            "--ready-timeout", "120", *_zenoh_args(network, "ground", keys)])
        code = ground.process.wait(480)
        ended_early = [c.name for c in group.children if not c.running]
    finally:
        group.stop_all()
    logs = tmp_path / "logs"
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, (code, summary, f"see {logs}")
    assert ended_early == ["ground"], (ended_early, f"see {logs}")
    assert summary["outcome"] == "completed", summary
    safe, problems = verdict(summary)
    # every step reached every agent it names, and each acknowledged it
    assert summary["refused"] == [] and summary["never_acknowledged"] == [], summary
    assert safe, (problems, summary)
    for host in HOSTS[1:]:
        text = (logs / f"{host}.log").read_text(errors="replace")
        assert "Traceback" not in text, f"{logs / host}.log"
    ground_log = (out / "ground.log").read_text(errors="replace")
    assert "Traceback" not in ground_log
