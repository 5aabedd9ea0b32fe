"""A launched flight: N SITL vehicles, N agents and the ground station as real processes,
with relays to put faults on their links (the tests' and the soak bench's real flights).

Everything on loopback on free ports (`PORT_RANGE`, clear of the demo's). Processes are
`launch.processes.ProcessGroup` children
(own process group, output in `<root>/logs/<name>.log`). Every Zenoh node gets the same
JSON5 config: peer mode, multicast AND gossip scouting off, so that a peer can only reach
another through the endpoints given (a relay in between cannot be bypassed by a locator
learnt by gossip). Optionally one agent's Zenoh links (both ways: its connects and the
others' connects to it) go through a `TcpRelay`, and one vehicle's MAVLink through a
`UdpRelay`; or (`relay_all`) every Zenoh link between the nodes passes the `TcpRelay`; or
(`ground_relay`) only the link between the ground station and one agent does.

The SITL fleet's homes lie 6 m apart along east under the mission's start row. A mission's
scripted outsiders (`world.traffic`) are reported by the stub from the mission's time 0 on
(`launch.traffic_start`: `wait_swarming()` starts them). A caller
injects its fault after `wait_swarming()`, watches the agents with `observer` (a silent
Zenoh peer that records every status), may run a one-shot ground command as an operator
would (`one_shot`), then calls `finish()` for a `FlightReport` (exit codes, tracebacks in
any log, the closest pair, each vehicle's armed/landed state read from the SITL itself).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import yaml

from visswarm_fly.launch.ground_tool import vehicle_state
from visswarm_fly.launch.observer import Observer
from visswarm_fly.launch.ports import SITL_LISTEN_OFFSET, free_port_block
from visswarm_fly.launch.processes import Child, ProcessGroup
from visswarm_fly.launch.relays import TcpRelay, UdpRelay
from visswarm_fly.launch.report import FlightReport, closest_pairs, traceback_of, trajectory_rows
from visswarm_fly.launch.traffic_start import SWARM_ON, TrafficStart, sitl_traffic_args
from visswarm_fly.mission.loader import load_mission

PORT_RANGE = (10000, 17999)  # the launched flights' ports (below the demo's, 22000-28999)
SWARM = "faults"
ZENOH_CONFIG = {
    "mode": "peer",
    "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    "connect": {"retry": {"period_init_ms": 250, "period_max_ms": 1000,
                          "period_increase_factor": 2}},
}
AGENT_RELAY_OFFSET = 20  # a relayed agent k listens for MAVLink on mav + 20 + k - 1


def warm_up(root: Path, mission: Mapping[str, object]) -> None:
    """Compile the core's Numba kernels once (on-disk cache) before any agent swarms: a
    cold cache stalls the first agent's loop for seconds at `swarm on`."""
    root.mkdir(parents=True, exist_ok=True)
    path = root / "warm-up.yaml"
    path.write_text(yaml.safe_dump(mission), encoding="utf-8")
    subprocess.run([sys.executable, "-m", "visswarm_fly.cli", "sim", str(path),
                    "--duration", "1", "--out", str(root / "warm-up")],
                   capture_output=True, timeout=300, check=True)


@dataclass
class FlightPlan:
    """How to set a launched flight up: its mission (mission-file data) and its relays."""

    name: str
    mission: Mapping[str, object]
    zenoh_relay: int | None = None  # agent id whose Zenoh links all pass a TcpRelay
    relay_all: bool = False  # every Zenoh link between the nodes passes the TcpRelay
    ground_relay: int | None = None  # agent id whose link with the ground station passes it
    mavlink_relay: int | None = None  # agent id whose MAVLink passes a UdpRelay
    ports: tuple[int, int] = PORT_RANGE  # where its free port blocks are drawn


class LocalFlight:
    """Start, fault, observe and stop one flight (see the module docstring)."""

    def __init__(self, root: Path, plan: FlightPlan) -> None:
        self.root, self.plan = root, plan
        root.mkdir(parents=True, exist_ok=True)
        self.logs = root / "logs"
        self.run_dir = root / "run"
        self.mission_path = root / "mission.yaml"
        self.mission_path.write_text(yaml.safe_dump(plan.mission), encoding="utf-8")
        mission = load_mission(self.mission_path)  # a bad mission fails here
        self.mission = mission
        self.origin, self.n = mission.origin, len(mission.agent_ids)
        self.zenoh_config = root / "zenoh.json5"
        self.zenoh_config.write_text(json.dumps(ZENOH_CONFIG), encoding="utf-8")
        self.mav = free_port_block(SITL_LISTEN_OFFSET + self.n, *plan.ports)
        self.zen = free_port_block(self.n + 1, *plan.ports)
        relayed = plan.zenoh_relay or plan.relay_all or plan.ground_relay
        self.relay_base = free_port_block(self.n + 1, *plan.ports) if relayed else None
        self.group = ProcessGroup(self.logs)
        self.traffic = TrafficStart(mission, self.group, self.run_dir / "ground.log")
        self.children: dict[str, Child] = {}  # the current process of each part
        self.started: list[Child] = []  # every process, restarts included (log names unique)
        self.zenoh_relay: TcpRelay | None = None
        self.mavlink_relay: UdpRelay | None = None
        self.observer: Observer | None = None
        self.ground_killed = False
        self.observed_poses: list[tuple[float, int, float, float, float]] = []

    # -------------------------------------------------------------- endpoints

    def _endpoint(self, me: int, k: int) -> str:
        """Where node `me` (0 = ground station) connects to reach node k."""
        relayed, ground = self.plan.zenoh_relay, self.plan.ground_relay
        through = self.plan.relay_all or relayed in (me, k) or {me, k} == {0, ground}
        if self.relay_base is not None and through:
            return f"tcp/127.0.0.1:{self.relay_base + k}"
        return f"tcp/127.0.0.1:{self.zen + k}"

    def _zenoh_args(self, me: int) -> list[str]:
        # Insecure on purpose: these tests are about faults, not security (tests/security
        # flies secured), and a raw observer / junk publisher must reach the decoders.
        args = ["--insecure", "--zenoh-config", str(self.zenoh_config),
                "--zenoh-listen", f"tcp/127.0.0.1:{self.zen + me}"]
        for k in range(self.n + 1):
            if k != me:
                args += ["--zenoh-connect", self._endpoint(me, k)]
        return args

    def agent_mavlink_port(self, agent_id: int) -> int:
        if agent_id == self.plan.mavlink_relay:
            return self.mav + AGENT_RELAY_OFFSET + agent_id - 1
        return self.mav + agent_id - 1

    # -------------------------------------------------------------- processes

    def start(self) -> None:
        if self.relay_base is not None:
            self.zenoh_relay = TcpRelay(
                {self.relay_base + k: self.zen + k for k in range(self.n + 1)})
        if self.plan.mavlink_relay is not None:
            k = self.plan.mavlink_relay
            self.mavlink_relay = UdpRelay(self.mav + k - 1, self.agent_mavlink_port(k))
        self.start_sitl()
        for k in range(1, self.n + 1):
            self.start_agent(k)
        self._start("ground", [
            "mission", "run", str(self.mission_path), "--out", str(self.run_dir),
            "--swarm", SWARM, "--ready-timeout", "90", *self._zenoh_args(0)])
        self.observer = Observer([f"tcp/127.0.0.1:{self.zen + k}" for k in range(1, self.n + 1)],
                                 self.zenoh_config, self.origin, SWARM)

    def _start(self, part: str, argv: list[str]) -> None:
        """Start `part` (a replacement is logged as `<part>-2`, ...; the old one must be gone)."""
        old = self.children.get(part)
        if old is not None:
            old.process.wait(10.0)
        count = sum(1 for c in self.started if c.name.split("-r")[0] == part)
        child = self.group.start(part if count == 0 else f"{part}-r{count + 1}", argv)
        self.children[part] = child
        self.started.append(child)

    def start_sitl(self) -> None:
        self._start("sitl", ["sitl", "--count", str(self.n), "--base-port", str(self.mav),
                             *sitl_traffic_args(self.mission, self.mission_path)])

    def start_agent(self, k: int) -> None:
        name = f"agent-{k}"
        self._start(name, [
            "agent", "--id", str(k), "--connect", f"udpin://127.0.0.1:{self.agent_mavlink_port(k)}",
            "--swarm", SWARM, "--mission", str(self.mission_path),
            "--log-dir", str(self.logs / name), *self._zenoh_args(k)])

    def signal(self, name: str, sig: int) -> None:
        self.group.signal(self.children[name], sig)
        if sig == signal.SIGKILL:
            self.children[name].process.wait(10.0)
            if name == "ground":
                self.ground_killed = True

    def one_shot(self, *command: str, wait: float = 5.0) -> subprocess.CompletedProcess[str]:
        """`visswarm-fly mission COMMAND...` as an operator runs it beside the running
        station (e.g. `one_shot("resume", "2")`), connected to every node (peer mode with
        gossip off delivers only to the peers a node is connected to)."""
        connect = [a for k in range(self.n + 1)
                   for a in ("--zenoh-connect", f"tcp/127.0.0.1:{self.zen + k}")]
        return subprocess.run(
            [sys.executable, "-m", "visswarm_fly.cli", "mission", *command, "--swarm", SWARM,
             "--wait", f"{wait:g}", "--insecure", "--zenoh-config", str(self.zenoh_config),
             *connect],
            capture_output=True, text=True, timeout=60 + wait,
        )

    def ground_log(self) -> str:
        path = self.run_dir / "ground.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def wait_ground(self, text: str, timeout: float) -> None:
        end = time.monotonic() + timeout
        while text not in self.ground_log():
            ground = self.children["ground"]
            dead = [n for n, c in self.children.items() if not c.running]
            assert not dead, f"{dead} ended before '{text}': see {self.logs}"
            assert time.monotonic() < end, f"no '{text}' in ground.log within {timeout:.0f} s"
            assert ground.running
            time.sleep(0.2)

    def wait_swarming(self, timeout: float = 150.0) -> float:
        """Until the ground station switched the swarm on and every agent reports swarming
        in OFFBOARD (its swarm-on effect done); returns then (monotonic s)."""
        self.wait_ground(SWARM_ON, timeout)
        self.traffic.poll(self.children["sitl"])  # the mission's traffic from its time 0
        assert self.observer is not None
        since = time.monotonic() - 1.0
        for k in range(1, self.n + 1):
            self.observer.wait_for(k, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD",
                                   30.0, "swarm in OFFBOARD", since=since)
        return time.monotonic()

    def wait_vehicles_down(self, timeout: float) -> None:
        end = time.monotonic() + timeout
        while True:
            states = [vehicle_state(self.mav, k - 1, 2.0) for k in range(1, self.n + 1)]
            if all(s is not None and s.landed and not s.armed for s in states):
                return
            assert time.monotonic() < end, f"vehicles not down within {timeout:.0f} s: {states}"
            time.sleep(1.0)

    def finish(self, timeout: float = 150.0) -> FlightReport:
        """Wait for the ground station to end (or, killed, for every vehicle down); stop all."""
        try:
            if self.ground_killed:
                self.wait_vehicles_down(timeout)
            else:
                self.children["ground"].process.wait(timeout)
            vehicles = {k: vehicle_state(self.mav, k - 1) for k in range(1, self.n + 1)}
        finally:
            self.close()
        summary_path = self.run_dir / "summary.json"
        closest, below = closest_pairs(trajectory_rows(self.run_dir / "trajectory.csv"))
        closest_seen, below_seen = closest_pairs(self.observed_poses)
        closest, below = min(closest, closest_seen), sorted(set(below) | set(below_seen))
        logs = sorted(self.logs.glob("*.log")) + sorted(self.logs.glob("*/*"))
        tracebacks = {p.name: tb for p in logs if (tb := traceback_of(p)) is not None}
        return FlightReport(
            exit_codes={c.name: c.process.returncode for c in self.started},
            tracebacks=tracebacks, closest_pair=closest, pairs_below_3m=below, vehicles=vehicles,
            summary=json.loads(summary_path.read_text()) if summary_path.exists() else None,
            logs=self.logs)

    def close(self) -> None:
        """Stop everything (SIGTERM, then SIGKILL); record every exit code. Idempotent."""
        if self.observer is not None:
            self.observed_poses = list(self.observer.poses)
            self.observer.close()
            self.observer = None
        ground = self.children.get("ground")
        if ground is not None and ground.running:
            self.group.stop([ground], grace=10.0)
        self.group.stop_all()
        for relay in (self.zenoh_relay, self.mavlink_relay):
            if relay is not None:
                relay.close()
        self.zenoh_relay = self.mavlink_relay = None
