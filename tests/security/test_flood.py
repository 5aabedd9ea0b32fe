# Over 400 lines: one real secured flight under a flood and the checks on it share its set-up.
"""A flood: one compromised node must not starve everyone, with real processes.

One secured flight on loopback: the SITL stub (3 vehicles), agents 1..3 and `mission
run`, all with `--keys` (TLS with mutual authentication, access control, signed
messages), at the SHIPPED timeouts (no stall, pose or ground-silence override). Once the
swarm flies towards its first goal, this test process opens a session with agent-2's
real key (a compromised drone: a second boot of agent-2) and floods for 60 s, from three
threads, everything its certificate may put:

- pose/2 as fast as the session can put: envelopes signed with the key (in the stamp
  window) around a well-formed pose that claims id 3, so that a receiver that checks one
  verifies the signature and decodes the JSON before it can drop it (`invalid`, or
  `replayed` for a repeat): the most work a receiver can be made to do for a small
  message (a pose with id 2 would be another process with agent 2's id, which agent 2
  rightly answers by holding);
- padded poses on pose/2 (whitespace inside the JSON: still a valid pose) just under and
  just over the intake's pose cap, and one of 200 kB (under the decoders' 256 kB);
- status/2 as fast as the session can put (a status claiming id 3), and padded statuses
  over the status cap.

Then, at the shipped 0.2 s stall timeout: no agent's watchdog trips and no agent holds
for ground-station silence (the station's heartbeats kept arriving), the station fires
its step during the flood and the agents 1 and 3 acknowledge it, the flight completes
(every step fired, everyone landed and disarmed), the loops' periods stay sane, and the
receivers' `dropped` counters (the agents' statuses and summaries, the station's record)
count the flood by reason (`rate_limited`, `too_large`).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.ground.flight_logs import assert_no_traceback
from tests.ports import FLOOD, free_port_block
from visswarm_fly.fadar import intake, keys
from visswarm_fly.fadar.messages import Pose, Status, encode_pose, encode_status
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.launch.ports import SITL_LISTEN_OFFSET, zenoh_args
from visswarm_fly.launch.processes import ProcessGroup
from visswarm_fly.security.keydir import DEFAULT_HOSTS, init_keydir
from visswarm_fly.security.node import SecureNode, export_node, load_node
from visswarm_fly.security.zenoh_config import MAX_RX_MESSAGE_BYTES, secure_settings

pytestmark = [pytest.mark.integration, pytest.mark.slow]

SWARM = "flooded"
FLOOD_S = 60.0  # s: a minute of flood
ENVELOPE_OVERHEAD = 4 + 1 + len("agent-2") + 24 + 64  # bytes around a payload of agent-2
POSE_CAP = intake.LIMITS["pose"].max_bytes
STATUS_CAP = intake.LIMITS["status"].max_bytes
HUGE_POSE = 200_000  # bytes: a valid pose the decoders' 256 kB limit would take
POOL_S = 5.0  # s a batch of sealed envelopes is put again and again
MISSION = {
    "name": "flooded",
    "swarm": {
        "agents": 3,
        "radius": 0.5,
        "start": {"positions": [[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [12.0, 0.0, 10.0]]},
    },
    "origin": {"lat": 50.0764, "lon": 14.4180, "alt": 300.0},
    "controller": {
        "response": "planar",
        "s_att": 3.0,
        "s_vis": 10.0,
        "drag": 0.75,
        "target": {"kp": 0.2, "ki": 0.0, "kd": 0.9, "max": 1.0},
    },
    # The shipped timeouts (stall 0.2 s, pose 0.5 s, ground silence 5 s / 20 s); a secured
    # agent takes no mission without a geofence.
    "flight": {
        "takeoff_altitude": 10.0,
        "max_speed": 3.0,
        "max_accel": 3.0,
        "geofence": {"min": [-60.0, -60.0, -1.0], "max": [60.0, 60.0, 30.0]},
    },
    # The flood starts as the first goal is taken (t ~ 0-5 s) and lasts 60 s.
    "steps": [
        {
            "at": 0.0,
            "name": "shared goal",
            "target": {"agents": "all", "position": [6.0, 8.0, 10.0]},
        },
        {
            "at": 35.0,
            "name": "during the flood",
            "target": {"agents": "all", "position": [6.0, 0.0, 10.0]},
        },
        {
            "at": 80.0,
            "name": "after the flood",
            "target": {"agents": "all", "position": [6.0, 6.0, 10.0]},
        },
        {"after": 6.0, "name": "land", "land": {"agents": "all"}},
    ],
}


def padded(payload: bytes, total: int) -> bytes:
    """`payload` (a JSON object) with spaces after its `{`, so that its envelope from
    agent-2 is `total` bytes: the same message to a JSON decoder."""
    spaces = total - ENVELOPE_OVERHEAD - len(payload)
    assert spaces >= 0, (total, len(payload))
    return b"{" + b" " * spaces + payload[1:]


class Flooder:
    """Agent-2's real key in a session of this test: puts from threads until stopped."""

    def __init__(self, node: SecureNode, connect: tuple[str, ...]) -> None:
        self.node = node
        self.session = open_session(node.zenoh_settings(ZenohSettings(connect=connect)))
        self.sent: Counter[str] = Counter()
        self.errors: list[str] = []
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads: list[threading.Thread] = []

    def _pool(self, payload: bytes, key: str) -> list[bytes]:
        """Distinct envelopes of `payload` (up to ~4 MB of them), sealed now: put again and
        again for POOL_S s (inside the receivers' 10 s stamp window), so that the puts go
        as fast as the session can put, not as fast as this process can sign. Each is
        verified by a receiver that lets it in (`invalid`: id 3 on pose/2; its repeats
        `replayed`): a real flood's cost, never a cheap refusal."""
        with self._lock:  # one Sealer, one sequence for every thread
            count = max(1, min(2000, 4_000_000 // len(payload)))
            return [self.node.sealer.seal(payload, time.time(), key) for _ in range(count)]

    def _loop(self, name: str, key: str, payloads: list[bytes]) -> None:
        import zenoh

        try:
            pools: list[list[bytes]] = []
            sealed = -POOL_S
            k = 0
            while not self._stop.is_set():
                if time.monotonic() - sealed >= POOL_S:
                    pools = [self._pool(payload, key) for payload in payloads]
                    sealed = time.monotonic()
                pool = pools[k % len(pools)]
                # the highest priority, never blocking: as fast as the session can put
                self.session.put(
                    key,
                    pool[(k // len(pools)) % len(pool)],
                    congestion_control=zenoh.CongestionControl.DROP,
                    priority=zenoh.Priority.REAL_TIME,
                    express=True,
                )
                self.sent[f"{name}.{len(pool[0])}"] += 1
                k += 1
        except Exception as error:  # the test fails on it (never silently)
            self.errors.append(repr(error))

    def start(self, name: str, key: str, payloads: list[bytes]) -> None:
        thread = threading.Thread(target=self._loop, args=(name, key, payloads), daemon=True)
        self._threads.append(thread)
        thread.start()

    def stop(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(10.0)

    def close(self) -> None:
        self.stop()
        with contextlib.suppress(Exception):
            self.session.close()


def _events(log_dir: Path) -> list[dict[str, Any]]:
    return [
        json.loads(line)
        for path in sorted(log_dir.glob("*.jsonl"))
        for line in path.read_text().splitlines()
        if line.strip()
    ]


def _wait(predicate: Callable[[], bool], timeout: float, what: str, ground: Any) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert ground.running, f"the ground station stopped while waiting for {what}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.2)


@pytest.mark.timeout(480)
def test_a_flood_from_a_compromised_agent_starves_nobody(tmp_path: Path) -> None:
    master = tmp_path / "master-keys"
    init_keydir(master, [1, 2, 3], DEFAULT_HOSTS, dt.datetime.now(dt.UTC), 30)
    own = {
        n: export_node(master, n, tmp_path / "keys" / n).path
        for n in ("ground", "agent-1", "agent-2", "agent-3")
    }
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION))
    mav = free_port_block(SITL_LISTEN_OFFSET + 3, *FLOOD)
    zen = free_port_block(4, *FLOOD)
    everyone = tuple(f"tcp/127.0.0.1:{zen + k}" for k in range(4))
    now = time.time()
    pose = encode_pose(
        Pose(id=3, seq=1, stamp=now, lat=50.0764, lon=14.4180, alt=310.0, vel_ned=(0.0, 0.0, 0.0))
    )
    status = encode_status(Status(id=3, seq=1, stamp=now, state="swarm"))
    pose2, status2 = keys.pose_key(SWARM, 2), keys.status_key(SWARM, 2)
    group = ProcessGroup(tmp_path / "logs")
    run = tmp_path / "run"
    flooder: Flooder | None = None
    try:
        group.start("sitl", ["sitl", "--count", "3", "--base-port", str(mav)])
        for k in (1, 2, 3):
            group.start(
                f"agent-{k}",
                [
                    "agent",
                    "--id",
                    str(k),
                    "--connect",
                    f"udpin://0.0.0.0:{mav + k - 1}",
                    "--swarm",
                    SWARM,
                    "--log-dir",
                    str(tmp_path / "logs" / f"agent-{k}"),
                    *zenoh_args(zen, k, 3, own[f"agent-{k}"]),
                ],
            )
        ground = group.start(
            "ground",
            [
                "mission",
                "run",
                str(path),
                "--out",
                str(run),
                "--swarm",
                SWARM,
                "--ready-timeout",
                "90",
                *zenoh_args(zen, 0, 3, own["ground"]),
            ],
        )
        log = run / "ground.log"
        in_the_air = "agent 3: target from ground accepted"
        _wait(
            lambda: log.exists() and in_the_air in log.read_text(),
            180.0,
            "the shared goal in the air",
            ground,
        )
        flooder = Flooder(load_node(master, "agent-2", SWARM), everyone)
        time.sleep(2.0)  # its links up
        started = time.monotonic()
        flooder.start("pose", pose2, [pose])
        flooder.start(
            "padded_pose",
            pose2,
            [padded(pose, POSE_CAP - 24), padded(pose, POSE_CAP + 24), padded(pose, HUGE_POSE)],
        )
        flooder.start(
            "status", status2, [status, status, status, padded(status, STATUS_CAP + 1024)]
        )
        while time.monotonic() - started < FLOOD_S:
            assert ground.running, "the ground station ended during the flood"
            time.sleep(0.5)
        flooder.stop()
        flood_s = time.monotonic() - started
        code = ground.process.wait(240)
    finally:
        if flooder is not None:
            flooder.close()
        group.stop_all()
    assert not flooder.errors, flooder.errors
    summary = json.loads((run / "summary.json").read_text())
    ground_log = (run / "ground.log").read_text()
    agents = {k: _events(tmp_path / "logs" / f"agent-{k}") for k in (1, 2, 3)}
    figures: dict[str, Any] = {
        "flood_s": round(flood_s, 1),
        "puts": dict(flooder.sent),
        "puts_per_s": round(sum(flooder.sent.values()) / flood_s),
        "ground_dropped": summary["ground_dropped"],
    }
    for k, events in agents.items():
        loops = [e for e in events if e["event"] == "loop"]
        final = [e for e in events if e["event"] == "summary"]
        figures[f"agent-{k}"] = {
            "summary": final[-1] if final else None,
            "worst_mean_period": max((e["period"] or 0.0 for e in loops), default=None),
            "stalls": [e for e in events if e["event"] in ("watchdog", "safety", "failsafe")],
        }
    (tmp_path / "figures.json").write_text(json.dumps(figures, indent=2))
    print(json.dumps(figures, indent=2))
    # The flood was a flood: thousands of puts a second, every kind of them.
    assert sum(flooder.sent.values()) / flood_s > 1000, figures["puts"]
    assert {n.split(".")[0] for n in flooder.sent} == {"pose", "padded_pose", "status"}
    # No agent's loop stalled past the shipped 0.2 s, nobody held for ground silence.
    for k, events in agents.items():
        assert not [e for e in events if e["event"] == "watchdog"], (k, figures[f"agent-{k}"])
        silent = [e for e in events if "ground station silent" in json.dumps(e)]
        assert not silent, (k, silent[:3])
        final = figures[f"agent-{k}"]["summary"]
        assert final is not None, k
        # Sane loops: on a busy 2-core box, generous; the watchdog above is the real bound.
        assert final["missed"] <= 0.1 * final["iterations"], (k, final)
        assert final["period_p99"] < 0.2, (k, final)
        assert figures[f"agent-{k}"]["worst_mean_period"] < 0.1, (k, figures[f"agent-{k}"])
    assert "ground station silent" not in ground_log
    assert "stalled" not in ground_log
    # The flight completed: every step fired, everyone landed and disarmed.
    assert code == 0 and summary["outcome"] == "completed", (code, summary["outcome"])
    assert summary["landed"] and summary["disarmed"], summary
    assert [s["name"] for s in summary["steps_fired"]] == [
        "shared goal",
        "during the flood",
        "after the flood",
        "land",
    ]
    during = [
        c
        for c in summary["commands"]
        if c["kind"] == "target"
        and c["own"]
        and c.get("fields", {}).get("position") == [6.0, 0.0, 10.0]
    ]
    assert during, summary["commands"]
    acks = {a for c in during for a, ack in c["acks"].items() if ack["accepted"]}
    assert {"1", "3"} <= acks, during
    # Every drop counted by reason: at the agents (pose/2's flood) and at the station.
    for k in (1, 2, 3):
        dropped = figures[f"agent-{k}"]["summary"]["dropped"]
        assert dropped.get("pose.rate_limited", 0) > 0, (k, dropped)
        assert dropped.get("pose.too_large", 0) > 0, (k, dropped)
    ground_dropped = summary["ground_dropped"]
    for reason in ("rate_limited", "too_large"):
        assert ground_dropped.get(reason, 0) > 0, (reason, ground_dropped)
    assert_no_traceback(tmp_path)


class Received:
    """Payload sizes a session's subscribers received, by key (Zenoh's threads write)."""

    def __init__(self) -> None:
        self.sizes: dict[str, list[int]] = {}
        self._lock = threading.Lock()

    def on_sample(self, sample: Any) -> None:
        with self._lock:
            self.sizes.setdefault(str(sample.key_expr), []).append(len(sample.payload))

    def of(self, key: str) -> list[int]:
        with self._lock:
            return list(self.sizes.get(key, []))


def _until(predicate: Callable[[], bool], timeout: float = 60.0) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.1)
    return predicate()


@pytest.mark.timeout(240)
def test_zenoh_drops_what_is_beyond_the_generated_size_limits(tmp_path: Path) -> None:
    """The generated config's `low_pass_filter` on real TLS sessions with the access
    control: on every kind of key a put one byte over its limit never arrives, while the
    put at the limit after it, on the same key, priority and transport (Zenoh keeps them
    in order), does. And `transport/link/rx/max_message_size`: a message over it is
    dropped by the receiving link (shared memory off: on one host Zenoh's shared-memory
    path carries large messages around the link's reassembly; the low-pass filter holds
    there too, as this test's first part shows: its sessions may use it)."""
    init_keydir(tmp_path, [1, 2], DEFAULT_HOSTS, dt.datetime.now(dt.UTC), 30)
    base = free_port_block(2, *FLOOD)
    listen = ZenohSettings(listen=(f"tcp/127.0.0.1:{base}",))
    connect = ZenohSettings(connect=(f"tcp/127.0.0.1:{base}",))
    swarm = "sized"
    limits = {item["id"]: item["size_limit"] for item in intake.zenoh_size_limits(swarm)}
    sessions = [
        open_session(secure_settings(listen, tmp_path, "ground", swarm)),
        open_session(secure_settings(connect, tmp_path, "agent-1", swarm)),
        open_session(secure_settings(connect, tmp_path, "agent-2", swarm)),
    ]
    ground, agent1, agent2 = sessions
    at_ground, at_agent1 = Received(), Received()
    try:
        ground.declare_subscriber(keys.pose_all(swarm), at_ground.on_sample)
        ground.declare_subscriber(keys.status_all(swarm), at_ground.on_sample)
        agent1.declare_subscriber(keys.cmd_key(swarm, keys.ALL), at_agent1.on_sample)
        agent1.declare_subscriber(keys.mission_key(swarm), at_agent1.on_sample)
        probe = keys.cmd_key(swarm, keys.ALL)
        assert _until(lambda: (ground.put(probe, b"up"), bool(at_agent1.of(probe)))[1])
        cases = [
            (agent2, at_ground, keys.pose_key(swarm, 2), limits["size-pose"]),
            (agent2, at_ground, keys.status_key(swarm, 2), limits["size-status"]),
            (ground, at_agent1, keys.cmd_key(swarm, keys.ALL), limits["size-cmd"]),
            (ground, at_agent1, keys.mission_key(swarm), limits["size-mission"]),
        ]
        import zenoh

        block = zenoh.CongestionControl.BLOCK  # never dropped at the sender's queue
        for node, _received, key, limit in cases:
            node.put(key, b"x" * (limit + 1), congestion_control=block)
            node.put(key, b"y" * limit, congestion_control=block)
        for _node, received, key, limit in cases:
            assert _until(lambda r=received, k=key, n=limit: n in r.of(k)), key
            assert limit + 1 not in received.of(key), key
        assert limits["size-pose"] == 4 * intake.LIMITS["pose"].max_bytes
    finally:
        for session in sessions:
            session.close()
    rx = (
        ("transport/link/rx/max_message_size", json.dumps(MAX_RX_MESSAGE_BYTES)),
        ("transport/shared_memory/enabled", "false"),
    )
    base = free_port_block(2, *FLOOD)
    receiver = open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{base}",), config_overrides=rx))
    sender = open_session(ZenohSettings(connect=(f"tcp/127.0.0.1:{base}",), config_overrides=rx))
    big = Received()
    try:
        receiver.declare_subscriber("big/**", big.on_sample)
        assert _until(lambda: (sender.put("big/probe", b"up"), bool(big.of("big/probe")))[1])
        sender.put("big/x", b"x" * (MAX_RX_MESSAGE_BYTES + 1024))
        sender.put("big/x", b"y" * (MAX_RX_MESSAGE_BYTES - 1024))  # its header fits too
        assert _until(lambda: MAX_RX_MESSAGE_BYTES - 1024 in big.of("big/x"))
        assert big.of("big/x") == [MAX_RX_MESSAGE_BYTES - 1024]
    finally:
        sender.close()
        receiver.close()
