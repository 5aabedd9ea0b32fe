"""Real parts for the agent's integration tests: SITL fleet, agent processes, a test ground link.

Ports: MAVLink and Zenoh base ports picked at random in 29000-32699 and checked free, so
concurrent test runs of other helpers (other ranges) and of ourselves do not collide.

Security: with `keys` (a key directory, e.g. the session's `swarm_keys` fixture) the
agents run with `--keys` and the test ground link joins as `ground` (TLS, access control,
signed messages); without, everything runs `--insecure` (tests about something else).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal

import yaml

from tests.ports import AGENT, free_port_block
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import Command, MessageError, Status, encode_command
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.launch.processes import keep_priority
from visswarm_fly.orders import order_of
from visswarm_fly.security.signed_codec import SignedCodec

SWARM = "agenttest"
PORT_RANGE = AGENT


def free_block(size: int) -> int:
    """A base port B such that B..B+size-1 are free for TCP and UDP on loopback."""
    return free_port_block(size, *PORT_RANGE)


def write_mission(path: Path, agents: int, flight: dict[str, Any] | None = None,
                  observation: dict[str, Any] | None = None) -> Path:
    """A small flight mission: ids 1..agents, homes 6 m apart along east like the SITL fleet."""
    data: dict[str, Any] = {
        "name": "agent-test",
        "swarm": {"agents": agents, "start": {
            "positions": [[6.0 * i, 0.0, 5.0] for i in range(agents)]}},
        "controller": {"s_vis": 1.5, "drag": 0.5, "target": {"kp": 0.3, "ki": 0.0, "kd": 1.2,
                                                              "max": 1.0}},
        # the shipped safety timeouts (the test's ground link heartbeats at 2 Hz)
        "flight": {"takeoff_altitude": 5.0, "max_speed": 3.0, "max_accel": 3.0,
                   **(flight or {})},
    }
    if observation:
        data["observation"] = observation
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


class AgentProcess:
    """`visswarm-fly agent` (`python -m visswarm_fly.cli agent`) for one id, own process group."""

    def __init__(self, agent_id: int, mav_base: int, zenoh_base: int, agents: int,
                 mission: Path | None, log_dir: Path, hooks: bool = False,
                 stall: float = 2.0, keys_dir: Path | None = None) -> None:
        self.id = agent_id
        listen = f"tcp/127.0.0.1:{zenoh_base + agent_id}"
        args = [sys.executable, "-m", "visswarm_fly.cli", "agent", "--id", str(agent_id),
                "--connect", f"udpin://127.0.0.1:{mav_base + agent_id - 1}", "--swarm", SWARM,
                "--zenoh-listen", listen, "--log-dir", str(log_dir)]
        if mission is not None:
            args += ["--mission", str(mission)]
        args += ["--keys", str(keys_dir)] if keys_dir is not None else ["--insecure"]
        for k in range(agents + 1):
            if k != agent_id:
                args += ["--zenoh-connect", f"tcp/127.0.0.1:{zenoh_base + k}"]
        env = dict(os.environ)
        if hooks:
            env["VISSWARM_TEST_HOOKS"] = "1"
            env["VISSWARM_TEST_STALL"] = str(stall)
        self.stderr_path = log_dir / f"agent-{agent_id}.stderr"
        self._stderr = self.stderr_path.open("wb")
        self.proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL,
                                     stderr=self._stderr, start_new_session=True,
                                     preexec_fn=keep_priority)

    def signal(self, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.proc.pid, sig)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.signal(signal.SIGTERM)
            try:
                self.proc.wait(8.0)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5.0)
        self._stderr.close()

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")


class SitlProcess:
    """`visswarm-fly sitl` in its own process (to be killed and started again on its ports)."""

    def __init__(self, count: int, mav_base: int, log_dir: Path, name: str = "sitl") -> None:
        self.stderr_path = log_dir / f"{name}.stderr"
        self._stderr = self.stderr_path.open("ab")
        args = [sys.executable, "-m", "visswarm_fly.cli", "sitl", "--count", str(count),
                "--base-port", str(mav_base)]
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=self._stderr,
                                     start_new_session=True, preexec_fn=keep_priority)

    def kill(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10.0)

    def stop(self) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(8.0)
            except subprocess.TimeoutExpired:
                self.kill()
        self._stderr.close()


def log_events(log_dir: Path, agent_id: int, event: str) -> list[dict[str, Any]]:
    """The agent's JSON log lines of one event kind (every run of that id in `log_dir`)."""
    import json

    found = []
    for path in sorted(log_dir.glob(f"agent-{agent_id}-*.jsonl")):
        for line in path.read_text().splitlines():
            with contextlib.suppress(ValueError):
                record = json.loads(line)
                if record.get("event") == event:
                    found.append(record)
    return found


class GroundLink:
    """The test's stand-in for the ground station: commands out, statuses in, heartbeat."""

    def __init__(self, zenoh_base: int, agents: int, heartbeat: bool = True,
                 keys_dir: Path | None = None, node: str = "ground") -> None:
        settings = ZenohSettings(
            listen=(f"tcp/127.0.0.1:{zenoh_base}",),
            connect=tuple(f"tcp/127.0.0.1:{zenoh_base + k}" for k in range(1, agents + 1)),
        )
        self.codec: Codec = PLAIN
        if keys_dir is not None:
            from visswarm_fly.security.node import load_node

            secure = load_node(keys_dir, node, SWARM)
            settings, self.codec = secure.zenoh_settings(settings), SignedCodec(secure)
        self.session = open_session(settings)
        self.lock = threading.RLock()
        self.statuses: dict[int, Status] = {}
        self.history: dict[int, list[Status]] = {}
        self.seq = int(time.time() * 1000)  # newer than any earlier run's
        self._sub = self.session.declare_subscriber(keys.status_all(SWARM), self._on_status)
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._heartbeat, daemon=True)
        self.heartbeat_on = heartbeat
        self.last_heartbeat = time.monotonic()
        self._beat.start()

    def _on_status(self, sample: Any) -> None:
        with self.lock:
            try:
                opened = self.codec.open(str(sample.key_expr), sample.payload.to_bytes(),
                                         time.time())
                status = decode_status(opened.payload)
            except MessageError:
                return
            self.statuses[status.id] = status
            self.history.setdefault(status.id, []).append(status)

    def _heartbeat(self) -> None:
        while not self._stop.wait(0.5):
            with self.lock:  # so that switching it off is final once the lock is free
                if self.heartbeat_on:
                    self.send("all", "heartbeat")
                    self.last_heartbeat = time.monotonic()

    def silence(self) -> float:
        """Stop the heartbeat; returns when the last one was sent (monotonic s)."""
        with self.lock:
            self.heartbeat_on = False
            return self.last_heartbeat

    def send(self, target: int | Literal["all"], kind: str, **fields: Any) -> int:
        return self.send_on(keys.cmd_key(SWARM, target), target, kind, **fields)

    def hand_out(self, text: str) -> None:
        """The ground station's mission hand-out on the mission key."""
        from visswarm_fly.fadar.messages import mission_text_hash

        self.send_on(keys.mission_key(SWARM), "all", "mission", mission_yaml=text,
                     mission_hash=mission_text_hash(text))

    def send_on(self, key: str, target: int | Literal["all"], kind: str,
                at: float | None = None, **fields: Any) -> int:
        # Numbered and put under one lock: the heartbeat thread sends too, and a command
        # put after a newer-numbered one would be dropped as out of order.
        with self.lock:
            self.seq += 1
            command = Command(seq=self.seq, stamp=time.time(), sender="test",
                              target=target, order=order_of(kind, **fields), at=at)
            self.session.put(key, self.codec.seal(encode_command(command), command.stamp, key))
            return self.seq

    def put_raw(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload)

    def status(self, agent_id: int) -> Status | None:
        with self.lock:
            return self.statuses.get(agent_id)

    def wait_for(self, agent_id: int, predicate: Callable[[Status], bool], timeout: float,
                 what: str = "") -> Status:
        end = time.monotonic() + timeout
        last = None
        while time.monotonic() < end:
            last = self.status(agent_id)
            if last is not None and predicate(last):
                return last
            time.sleep(0.05)
        raise AssertionError(f"agent {agent_id}: timed out waiting for {what}; last status {last}")

    def command(self, target: int, kind: str, timeout: float = 10.0, **fields: Any) -> Status:
        """Send a command to one agent and wait for its acknowledgement (accepted or not)."""
        seq = self.send(target, kind, **fields)
        return self.wait_for(target, lambda s: s.ack is not None and s.ack.seq == seq, timeout,
                             f"ack of {kind}")

    def close(self) -> None:
        self._stop.set()
        self._beat.join(2.0)
        with contextlib.suppress(Exception):
            self._sub.undeclare()
        self.session.close()


@contextlib.contextmanager
def agents_running(agents: list[AgentProcess]) -> Iterator[list[AgentProcess]]:
    try:
        yield agents
    finally:
        for agent in agents:
            agent.stop()


def set_message_interval(mav_base: int, index: int, msgid: int, interval_us: float) -> None:
    """Ask SITL vehicle `index` (a ground tool on its port) to change one stream's rate."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{mav_base + 40 + index}",
                                      source_system=250, source_component=190)
    try:
        for _ in range(3):
            conn.mav.command_long_send(index + 1, 1, 511, 0, msgid, interval_us, 0, 0, 0, 0, 0)
            if conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5) is not None:
                return
    finally:
        conn.close()
    raise AssertionError("SET_MESSAGE_INTERVAL not acknowledged")


def enu_of(position_ned: tuple[float, float, float], index: int) -> tuple[float, float, float]:
    """SITL local NED about vehicle `index`'s home (6 m east per index) -> mission ENU, m."""
    n, e, d = position_ned
    return (e + 6.0 * index, n, -d)


def take_off(ground: GroundLink, agent_id: int, altitude: float = 5.0) -> None:
    ground.wait_for(agent_id, lambda s: s.state == "idle", 30.0, "idle status")
    status = ground.command(agent_id, "takeoff", altitude=altitude)
    assert status.ack is not None and status.ack.accepted, status.ack
    ground.wait_for(agent_id, lambda s: s.state == "hold" and s.in_air, 30.0, "airborne hold")


def swarm_on(ground: GroundLink, agent_id: int, hold: bool = True) -> Status:
    """Swarm on, offboard; `hold`: then `target here` (swarm on alone leaves a follower)."""
    status = ground.command(agent_id, "swarm", on=True)
    assert status.ack is not None and status.ack.accepted, status.ack
    ground.wait_for(agent_id, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD",
                    10.0, "offboard swarm")
    if hold:
        status = ground.command(agent_id, "target", here=True)
        assert status.ack is not None and status.ack.accepted, status.ack
    return ground.wait_for(agent_id, lambda s: s.state == "swarm" and s.flight_mode == "OFFBOARD"
                           and (s.target is not None or not hold), 10.0, "offboard swarm")


def land(ground: GroundLink, agent_id: int) -> None:
    status = ground.command(agent_id, "land")
    assert status.ack is not None and status.ack.accepted, status.ack
    ground.wait_for(agent_id, lambda s: s.state == "idle" and not s.in_air, 40.0, "landed")


def set_mode(mav_base: int, index: int, main_mode: int, sub_mode: int) -> None:
    """A pilot's ground tool switches SITL vehicle `index` to a PX4 custom mode."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{mav_base + 40 + index}",
                                      source_system=251, source_component=190)
    try:
        for _ in range(3):
            conn.mav.command_long_send(index + 1, 1, 176, 0, 1, main_mode, sub_mode, 0, 0, 0, 0)
            ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
            if ack is not None and ack.command == 176:
                assert ack.result == 0, ack
                return
    finally:
        conn.close()
    raise AssertionError("DO_SET_MODE not acknowledged")
