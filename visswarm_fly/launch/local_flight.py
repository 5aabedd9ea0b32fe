"""A fault flight: N SITL vehicles, N agents and the ground station as real processes.

Everything on loopback on free ports (range 10000-17999, so that the other test packages'
ranges never collide). Processes are `visswarm_fly.demo.processes.ProcessGroup` children
(own process group, output in `<root>/logs/<name>.log`). Every Zenoh node gets the same
JSON5 config: peer mode, multicast AND gossip scouting off, so that a peer can only reach
another through the endpoints given (a relay in between cannot be bypassed by a locator
learnt by gossip). Optionally one agent's Zenoh links (both ways: its connects and the
others' connects to it) go through a `TcpRelay`, and one vehicle's MAVLink through a
`UdpRelay`; or (`relay_all`) every Zenoh link between the nodes passes the `TcpRelay`; or
(`ground_relay`) only the link between the ground station and one agent does.

The mission (3 agents; tests/rehearsal/flight.py's `fault_mission`, the shipped timeouts):
take off to 5 m, fly to the start row, swarm on, a shared target 12 m north at mission time
8 s, land when there (or after 25 s); the SITL fleet's homes under the start row. A test
injects its fault after `wait_swarming()`, watches the agents with `observer` (a silent Zenoh peer that
records every status), then calls `finish()` for a `FlightReport` with what every test
checks: exit codes, tracebacks in any log, the closest pair in `trajectory.csv`, and each
vehicle's armed/landed state read from the SITL itself.
"""

from __future__ import annotations

import contextlib
import csv
import json
import signal
import subprocess
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tests.faults.relay import TcpRelay, UdpRelay
from tests.ports import FAULTS, free_port_block
from tests.rehearsal.flight import fault_mission
from visswarm_fly.demo.orchestra import SITL_LISTEN_OFFSET
from visswarm_fly.demo.processes import Child, ProcessGroup
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.geodesy import geodetic_to_enu
from visswarm_fly.fadar.messages import MessageError, Status, decode_pose, decode_status
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.mission.schema import Origin

PORT_RANGE = FAULTS
SWARM = "faults"
ZENOH_CONFIG = {
    "mode": "peer",
    "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    "connect": {"retry": {"period_init_ms": 250, "period_max_ms": 1000,
                          "period_increase_factor": 2}},
}  # fmt: skip
AGENT_RELAY_OFFSET = 20  # a relayed agent k listens for MAVLink on mav + 20 + k - 1


def warm_up(root: Path) -> None:
    """Compile the core's Numba kernels once (on-disk cache) before any agent swarms: a
    cold cache stalls the first agent's loop for seconds at `swarm on`."""
    root.mkdir(parents=True, exist_ok=True)
    mission = root / "warm-up.yaml"
    mission.write_text(yaml.safe_dump(fault_mission(3, "warm-up")), encoding="utf-8")
    subprocess.run([sys.executable, "-m", "visswarm_fly.cli", "sim", str(mission),
                    "--duration", "1", "--out", str(root / "warm-up")],
                   capture_output=True, timeout=300, check=True)  # fmt: skip


# ---------------------------------------------------------------------------- observer


@dataclass(frozen=True)
class Seen:
    """One status as the observer received it (monotonic s)."""

    at: float
    status: Status


class Observer:
    """A silent Zenoh peer (no heartbeat, no listen) connected to every agent: it records
    every status, and every pose as (monotonic s, id, ENU position m) for the pair check
    (independent of the ground station's trajectory.csv, which ends with the station)."""

    def __init__(self, endpoints: list[str], config_file: Path, origin: Origin) -> None:
        self.session = open_session(ZenohSettings(connect=tuple(endpoints),
                                                  config_file=str(config_file)))
        self.origin = origin
        self.lock = threading.Lock()
        self.history: dict[int, list[Seen]] = defaultdict(list)
        self.poses: list[tuple[float, int, float, float, float]] = []
        self.speeds: list[tuple[float, int, float]] = []  # (monotonic s, id, horizontal m/s)
        self._subs = [
            self.session.declare_subscriber(keys.status_all(SWARM), self._on_status),
            self.session.declare_subscriber(keys.pose_all(SWARM), self._on_pose),
        ]

    def _on_pose(self, sample: Any) -> None:  # Zenoh's thread: decode and append only
        try:
            pose = decode_pose(sample.payload.to_bytes())
        except MessageError:
            return
        e, n, u = geodetic_to_enu(pose.lat, pose.lon, pose.alt, self.origin)
        with self.lock:
            now = time.monotonic()
            self.poses.append((now, pose.id, float(e), float(n), float(u)))
            self.speeds.append((now, pose.id, float(np.hypot(pose.vel_ned[0], pose.vel_ned[1]))))

    def _on_status(self, sample: Any) -> None:  # Zenoh's thread: only append
        try:
            status = decode_status(sample.payload.to_bytes())
        except MessageError:
            return
        with self.lock:
            self.history[status.id].append(Seen(time.monotonic(), status))

    def latest(self, agent_id: int) -> Seen | None:
        with self.lock:
            seen = self.history.get(agent_id)
            return seen[-1] if seen else None

    def since(self, agent_id: int, t0: float) -> list[Seen]:
        with self.lock:
            return [s for s in self.history.get(agent_id, []) if s.at >= t0]

    def wait_for(self, agent_id: int, predicate: Callable[[Status], bool], timeout: float,
                 what: str, since: float = 0.0) -> Seen:
        """The first status (received after `since`) that satisfies `predicate`."""
        end = time.monotonic() + timeout
        while True:
            for seen in self.since(agent_id, since):
                if predicate(seen.status):
                    return seen
            if time.monotonic() > end:
                raise AssertionError(
                    f"agent {agent_id}: no status with {what} within {timeout:.0f} s; "
                    f"last {self.latest(agent_id)}")
            time.sleep(0.1)

    def close(self) -> None:
        for sub in self._subs:
            with contextlib.suppress(Exception):
                sub.undeclare()
        self.session.close()


# ---------------------------------------------------------------------------- vehicles


@dataclass(frozen=True)
class VehicleState:
    armed: bool
    landed: bool  # EXTENDED_SYS_STATE says on the ground
    altitude: float  # m above home
    position_ned: tuple[float, float, float]  # m about its home


def _ground_tool(mav: int, index: int) -> Any:
    from pymavlink import mavutil

    return mavutil.mavlink_connection(f"udpout:127.0.0.1:{mav + SITL_LISTEN_OFFSET + index}",
                                      source_system=252, source_component=190)


def vehicle_state(mav: int, index: int, timeout: float = 5.0) -> VehicleState | None:
    """Vehicle `index` as a ground tool on its port sees it (None: no answer)."""
    from pymavlink import mavutil

    conn = _ground_tool(mav, index)
    got: dict[str, Any] = {}
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end and len(got) < 3:
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                    mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = conn.recv_match(type=["HEARTBEAT", "EXTENDED_SYS_STATE", "LOCAL_POSITION_NED"],
                                  blocking=True, timeout=0.5)
            if msg is not None and msg.get_srcSystem() == index + 1:
                got[msg.get_type()] = msg
    finally:
        conn.close()
    if len(got) < 3:
        return None
    local = got["LOCAL_POSITION_NED"]
    return VehicleState(
        armed=bool(got["HEARTBEAT"].base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
        landed=got["EXTENDED_SYS_STATE"].landed_state == mavutil.mavlink.MAV_LANDED_STATE_ON_GROUND,
        altitude=-float(local.z),
        position_ned=(float(local.x), float(local.y), float(local.z)),
    )


def pilot_lands(mav: int, index: int) -> None:
    """A pilot's ground tool commands vehicle `index` to land (MAV_CMD_NAV_LAND)."""
    from pymavlink import mavutil

    conn = _ground_tool(mav, index)
    try:
        for _ in range(10):
            conn.mav.command_long_send(index + 1, 1, mavutil.mavlink.MAV_CMD_NAV_LAND, 0,
                                       0, 0, 0, float("nan"), float("nan"), float("nan"), 0)
            ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
            if ack is not None and ack.command == mavutil.mavlink.MAV_CMD_NAV_LAND:
                assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, ack
                return
    finally:
        conn.close()
    raise AssertionError(f"vehicle {index + 1}: NAV_LAND not acknowledged")


# ---------------------------------------------------------------------------- report


@dataclass
class FlightReport:
    """What every fault test checks, gathered after the flight."""

    exit_codes: dict[str, int | None]
    tracebacks: dict[str, str]  # log name -> the first traceback's tail
    closest_pair: float  # m, over trajectory.csv and the observer's poses
    pairs_below_3m: list[tuple[int, int]]
    vehicles: dict[int, VehicleState | None]  # by agent id
    summary: dict[str, Any] | None
    logs: Path

    def assert_safe(self, expected_exit: dict[str, int | None] | None = None,
                    ignore: tuple[str, ...] = ()) -> None:
        """No traceback, exit codes as expected (default 0; `ignore`: not checked), no pair
        < 3 m, every vehicle down and disarmed."""
        assert not self.tracebacks, f"tracebacks in {self.logs}: {self.tracebacks}"
        codes = {n: c for n, c in self.exit_codes.items() if n not in ignore}
        expected = {name: 0 for name in codes} | (expected_exit or {})
        assert codes == expected, f"exit codes (see {self.logs})"
        assert not self.pairs_below_3m, (self.pairs_below_3m, self.closest_pair)
        for agent_id, state in self.vehicles.items():
            assert state is not None, f"vehicle {agent_id}: no telemetry at the end"
            assert state.landed and not state.armed, f"vehicle {agent_id} at the end: {state}"


def trajectory_rows(path: Path) -> list[tuple[float, int, float, float, float]]:
    """(t s, id, x, y, z m ENU) of a run directory's trajectory.csv ([] if none)."""
    if not path.exists():
        return []
    with open(path) as f:
        return [(float(r["t"]), int(float(r["id"])), float(r["x"]), float(r["y"]), float(r["z"]))
                for r in csv.DictReader(f)]  # fmt: skip


def closest_pairs(rows: list[tuple[float, int, float, float, float]],
                  window: float = 0.3) -> tuple[float, list[tuple[int, int]]]:
    """Closest distance between agents whose poses (t, id, x, y, z) are at most `window` s
    apart, and the pairs that came closer than 3 m."""
    latest: dict[int, tuple[float, np.ndarray]] = {}
    closest, below = float("inf"), set()
    for t, agent_id, x, y, z in sorted(rows):
        here = np.array([x, y, z])
        latest[agent_id] = (t, here)
        for other, (t_other, there) in latest.items():
            if other != agent_id and t - t_other <= window:
                d = float(np.linalg.norm(here - there))
                closest = min(closest, d)
                if d < 3.0:
                    below.add((min(agent_id, other), max(agent_id, other)))
    return closest, sorted(below)


def _traceback(log: Path, ground_log: str) -> str | None:
    """The first traceback of `log` (None: no traceback). No traceback is tolerated."""
    text = log.read_text(errors="replace")
    marker = "Traceback (most recent call last):"
    if marker not in text:
        return None
    return marker + text.split(marker, 1)[1][:1500]


# ---------------------------------------------------------------------------- the flight


@dataclass
class FlightPlan:
    """How to set a fault flight up."""

    name: str
    agents: int = 3
    zenoh_relay: int | None = None  # agent id whose Zenoh links all pass a TcpRelay
    relay_all: bool = False  # every Zenoh link between the nodes passes the TcpRelay
    ground_relay: int | None = None  # agent id whose link with the ground station passes it
    mavlink_relay: int | None = None  # agent id whose MAVLink passes a UdpRelay
    flight: dict[str, float] = field(default_factory=dict)  # mission `flight:` overrides
    mission: dict[str, Any] | None = None  # a whole mission instead of fault_mission()


class FaultFlight:
    """Start, fault, observe and stop one flight (see the module docstring)."""

    def __init__(self, root: Path, plan: FlightPlan) -> None:
        self.root, self.plan, self.n = root, plan, plan.agents
        root.mkdir(parents=True, exist_ok=True)
        self.logs = root / "logs"
        self.run_dir = root / "run"
        self.mission_path = root / "mission.yaml"
        mission = plan.mission or fault_mission(self.n, plan.name, **plan.flight)
        self.mission_path.write_text(yaml.safe_dump(mission), encoding="utf-8")
        self.origin = load_mission(self.mission_path).origin  # a bad mission fails here
        self.zenoh_config = root / "zenoh.json5"
        self.zenoh_config.write_text(json.dumps(ZENOH_CONFIG), encoding="utf-8")
        self.mav = free_port_block(SITL_LISTEN_OFFSET + self.n, *PORT_RANGE)
        self.zen = free_port_block(self.n + 1, *PORT_RANGE)
        relayed = plan.zenoh_relay or plan.relay_all or plan.ground_relay
        self.relay_base = free_port_block(self.n + 1, *PORT_RANGE) if relayed else None
        self.group = ProcessGroup(self.logs)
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
            "--swarm", SWARM, "--ready-timeout", "90", *self._zenoh_args(0)])  # fmt: skip
        self.observer = Observer([f"tcp/127.0.0.1:{self.zen + k}" for k in range(1, self.n + 1)],
                                 self.zenoh_config, self.origin)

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
        self._start("sitl", ["sitl", "--count", str(self.n), "--base-port", str(self.mav)])

    def start_agent(self, k: int) -> None:
        name = f"agent-{k}"
        self._start(name, [
            "agent", "--id", str(k), "--connect", f"udpin://127.0.0.1:{self.agent_mavlink_port(k)}",
            "--swarm", SWARM, "--mission", str(self.mission_path),
            "--log-dir", str(self.logs / name), *self._zenoh_args(k)])  # fmt: skip

    def signal(self, name: str, sig: int) -> None:
        self.group.signal(self.children[name], sig)
        if sig == signal.SIGKILL:
            self.children[name].process.wait(10.0)
            if name == "ground":
                self.ground_killed = True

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
        self.wait_ground("switching the swarm on: done", timeout)
        assert self.observer is not None
        since = time.monotonic() - 1.0
        for k in range(1, self.n + 1):
            self.observer.wait_for(k, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD",
                                   30.0, "swarm in OFFBOARD", since=since)  # fmt: skip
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
        ground_log = self.ground_log()
        tracebacks = {p.name: tb for p in logs if (tb := _traceback(p, ground_log)) is not None}
        return FlightReport(
            exit_codes={c.name: c.process.returncode for c in self.started},
            tracebacks=tracebacks, closest_pair=closest, pairs_below_3m=below, vehicles=vehicles,
            summary=json.loads(summary_path.read_text()) if summary_path.exists() else None,
            logs=self.logs)  # fmt: skip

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
