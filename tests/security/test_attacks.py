"""The attacks of the threat model (docs/flight.md) against an AIRBORNE secured flight,
with real processes on loopback.

One flight: the SITL stub (3 vehicles), agents 1..3 and `mission run`, all with `--keys`
(TLS with mutual authentication, the swarm's access control, signed messages). Once the
swarm is on, from this test process:

(a) an outsider without a certificate (plain tcp/) puts `target` on cmd/all;
(b) agent-2's real key in a second session (a compromised drone) puts `target` on
    cmd/all, a mission, a pose and a status for agent 3 (the access control drops them
    inside Zenoh: nothing arrives), and on its own pose/2 a relayed genuine pose of agent
    3 (`wrong_signer`) and a pose claiming id 3 (`invalid`);
(c) a captured genuine ground command (a heartbeat, the shared-goal target) replayed at
    once (`replayed`) and 11 s later (`stale`);
(d) the captured mission hand-out and the shared-goal command with one byte changed
    (`bad_signature`);
(e) a heartbeat with sequence 2^53 signed by agent-2's key (dropped by the access
    control, and `wrong_signer` where it is relayed on cmd/all), and one signed with the
    ground key by another process (accepted: it moves that process's boot only);
(f) agent-4, revoked before the flight: its agent refuses to start (exit 2) and its
    certificate's `target` on cmd/all reaches nobody.

Relaying and replaying on cmd/all and mission needs a session the access control lets
put there: the test uses one with the ground's certificate (a man in the middle, a
router that forwards), whose OWN signing key is never used for an attack message except
the 2^53 heartbeat of (e). Then the ground station's later commands are obeyed, the
flight completes with every step fired, no pair below 3 m, no attack command was ever
acknowledged, every rejection that reaches an agent is in its status by reason, and the
ground station's record has only genuine poses.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import math
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tests.ground.flight_logs import assert_no_traceback
from tests.ports import SECURED_FLIGHTS, free_port_block
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.geodesy import enu_to_geodetic
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import (
    Command,
    MessageError,
    Pose,
    Status,
    encode_command,
    encode_pose,
    encode_status,
    mission_text_hash,
)
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.launch.ports import SITL_LISTEN_OFFSET, zenoh_args
from visswarm_fly.launch.processes import ProcessGroup
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.orders import order_of
from visswarm_fly.security.keydir import DEFAULT_HOSTS, KeyDir, init_keydir
from visswarm_fly.security.keyring import revoke
from visswarm_fly.security.node import SecureNode, export_node, load_node
from visswarm_fly.security.signed_codec import SignedCodec

pytestmark = [pytest.mark.integration, pytest.mark.slow]

SWARM = "attacked"
EVIL = (30.0, 30.0, 10.0)  # m ENU: where an obeyed attack would send the swarm
FORGED = (-25.0, -25.0, 10.0)  # m ENU: where forged poses of agent 3 claim it is
MISSION = {
    "name": "under-attack",
    "swarm": {"agents": 3, "radius": 0.5,
              "start": {"positions": [[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [12.0, 0.0, 10.0]]}},
    "origin": {"lat": 50.0764, "lon": 14.4180, "alt": 300.0},
    "controller": {"response": "planar", "s_att": 3.0, "s_vis": 10.0, "drag": 0.75,
                   "target": {"kp": 0.2, "ki": 0.0, "kd": 0.9, "max": 1.0}},
    # The shipped timeouts (stall_timeout 0.2 s). A secured agent takes no mission without a
    # geofence.
    "flight": {"takeoff_altitude": 10.0, "max_speed": 3.0, "max_accel": 3.0,
               "geofence": {"min": [-60.0, -60.0, -1.0], "max": [60.0, 60.0, 30.0]}},
    "steps": [
        {"at": 0.0, "name": "shared goal",
         "target": {"agents": "all", "position": [6.0, 8.0, 10.0]}},
        {"at": 45.0, "name": "after the attacks",
         "target": {"agents": "all", "position": [6.0, 0.0, 10.0]}},
        {"after": 6.0, "name": "land", "land": {"agents": "all"}},
    ],
}


def _held(logs: Path) -> dict[str, list[dict[str, Any]]]:
    """Each agent's watchdog, safety and failsafe events (stacks cut to their last frame)."""
    held: dict[str, list[dict[str, Any]]] = {}
    for log in sorted(logs.glob("agent-*/*.jsonl")):
        events = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
        kept = [e for e in events if e.get("event") in ("watchdog", "safety", "failsafe")]
        held[log.parent.name] = [{**e, "stack": str(e.get("stack", ""))[-300:]} for e in kept]
    return held


class Tap:
    """A Zenoh session of this test: captures raw samples, opens statuses with `codec`."""

    def __init__(self, settings: ZenohSettings, node: SecureNode | None) -> None:
        self.node = node
        self.codec = SignedCodec(node) if node is not None else None
        self.session = open_session(settings)
        self.lock = threading.Lock()
        self.raw: dict[str, list[bytes]] = {}
        self.sent: set[bytes] = set()  # what this tap put itself (Zenoh loops it back)
        self.history: dict[int, list[Status]] = {}
        self._subs: list[Any] = []

    def capture(self, key_expr: str) -> None:
        def on_sample(sample: Any) -> None:
            key, data = str(sample.key_expr), sample.payload.to_bytes()
            with self.lock:
                self.raw.setdefault(key, []).append(data)
                if self.codec is not None and "/status/" in key:
                    with contextlib.suppress(MessageError, ValueError):
                        status = decode_status(self.codec.open(key, data, time.time()).payload)
                        self.history.setdefault(status.id, []).append(status)

        self._subs.append(self.session.declare_subscriber(key_expr, on_sample))

    def genuine(self, key: str, marker: bytes = b"") -> list[bytes]:
        """Captured envelopes on `key` signed by `ground` (or `agent-<k>` for pose/k) and
        containing `marker`, put by somebody else than this tap; oldest first."""
        with self.lock:
            found = [d for d in self.raw.get(key, []) if d not in self.sent and marker in d]
        signer = f"agent-{key.rsplit('/', 1)[1]}" if "/pose/" in key else "ground"
        return [d for d in found if d[5 : 5 + d[4]] == signer.encode()]

    def statuses(self) -> dict[int, list[Status]]:
        with self.lock:
            return {k: list(v) for k, v in self.history.items()}

    def put(self, key: str, data: bytes) -> None:
        import zenoh

        with self.lock:
            self.sent.add(data)
        self.session.put(key, data, congestion_control=zenoh.CongestionControl.BLOCK,
                         priority=zenoh.Priority.REAL_TIME)

    def close(self) -> None:
        for sub in self._subs:
            with contextlib.suppress(Exception):
                sub.undeclare()
        self.session.close()


def _command(kind: str, seq: int, sender: str = "ground", **fields: Any) -> bytes:
    command = Command(seq=seq, stamp=time.time(), sender=sender, target="all",
                      order=order_of(kind, **fields))
    return encode_command(command)


def _sealed(node: SecureNode, payload: bytes, key: str) -> bytes:
    return node.sealer.seal(payload, time.time(), key)


def _tamper(data: bytes) -> bytes:
    """`data` (an envelope) with one payload byte changed."""
    at = 5 + data[4] + 24 + 20  # past magic, signer, boot id, seq, stamp: inside the JSON
    return data[:at] + bytes([data[at] ^ 0x01]) + data[at + 1 :]


def _wait(predicate: Any, timeout: float, what: str, group: ProcessGroup, ground: Any) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert ground.running, f"the ground station stopped while waiting for {what}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.2)


@contextlib.contextmanager
def _taps(*taps: Tap) -> Iterator[None]:
    try:
        yield
    finally:
        for tap in taps:
            tap.close()


@pytest.fixture(scope="module")
def attack_keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path: Path = tmp_path_factory.mktemp("attack-keys")
    init_keydir(path, [1, 2, 3, 4], DEFAULT_HOSTS, dt.datetime.now(dt.UTC), 30)
    return path


@pytest.mark.timeout(300)
def test_attacks_on_an_airborne_secured_flight_change_nothing(
    tmp_path: Path, attack_keys: Path
) -> None:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION))
    mission = load_mission(path)
    mav = free_port_block(SITL_LISTEN_OFFSET + 3, *SECURED_FLIGHTS)
    zen = free_port_block(5, *SECURED_FLIGHTS)
    everyone = tuple(f"tcp/127.0.0.1:{zen + k}" for k in range(4))
    # Agent-4's certificate and Zenoh config while it was still trusted; then revoked.
    revoked_node = load_node(attack_keys, "agent-4", SWARM)
    revoked_settings = revoked_node.zenoh_settings(ZenohSettings(connect=everyone))
    # Each real node runs on its own directory exported from the master copy attack_keys;
    # agent-4's was made while it was trusted, and gets the list copied in as an operator would.
    agent4 = export_node(attack_keys, "agent-4", tmp_path / "keys" / "agent-4").path
    revoke(KeyDir(attack_keys), ["agent-4"], dt.datetime.now(dt.UTC))
    (agent4 / "revoked.crl").write_bytes(KeyDir(attack_keys).revocation_list.read_bytes())
    own = {n: export_node(attack_keys, n, tmp_path / "keys" / n).path
           for n in ("ground", "agent-1", "agent-2", "agent-3")}
    refused = subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "agent", "--id", "4", "--connect",
         "udpin://127.0.0.1:1", "--swarm", SWARM, "--keys", str(agent4)],
        capture_output=True, text=True, timeout=60,
    )
    assert refused.returncode == 2 and "agent-4 is revoked" in refused.stderr, refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1

    network = load_node(attack_keys, "ground", SWARM)  # the man in the middle's session
    compromised = load_node(attack_keys, "agent-2", SWARM)  # a second agent-2 boot
    evil_seqs: set[int] = set()
    group = ProcessGroup(tmp_path / "logs")
    run = tmp_path / "run"
    try:
        group.start("sitl", ["sitl", "--count", "3", "--base-port", str(mav)])
        for k in (1, 2, 3):
            group.start(f"agent-{k}", [
                "agent", "--id", str(k), "--connect", f"udpin://0.0.0.0:{mav + k - 1}",
                "--swarm", SWARM, "--log-dir", str(tmp_path / "logs" / f"agent-{k}"),
                *zenoh_args(zen, k, 3, own[f"agent-{k}"])])
        tap = Tap(network.zenoh_settings(ZenohSettings(connect=everyone)), network)
        mole = Tap(compromised.zenoh_settings(ZenohSettings(connect=everyone)), compromised)
        ghost = Tap(revoked_settings, None)
        outsider = Tap(ZenohSettings(connect=everyone), None)
        with _taps(tap, mole, ghost, outsider):
            for expr in (keys.cmd_key(SWARM, keys.ALL), keys.mission_key(SWARM),
                         keys.pose_all(SWARM), keys.status_all(SWARM)):
                tap.capture(expr)
            ground = group.start("ground", [
                "mission", "run", str(path), "--out", str(run), "--swarm", SWARM,
                "--ready-timeout", "90", *zenoh_args(zen, 0, 3, own["ground"])])
            log = run / "ground.log"
            in_the_air = "agent 3: target from ground accepted"
            _wait(lambda: log.exists() and in_the_air in log.read_text(), 150.0,
                  "the shared goal in the air", group, ground)
            cmd_all, mission_key = keys.cmd_key(SWARM, keys.ALL), keys.mission_key(SWARM)
            pose3, status3 = keys.pose_key(SWARM, 3), keys.status_key(SWARM, 3)
            pose2 = keys.pose_key(SWARM, 2)
            lat, lon, alt = enu_to_geodetic(np.asarray(FORGED), mission.origin)
            forged = Pose(id=3, seq=2**53, stamp=time.time(), lat=float(lat), lon=float(lon),
                          alt=float(alt), vel_ned=(0.0, 0.0, 0.0))
            for round_ in range(3):  # a few times: nothing may get through even once
                seq = 2**53 - 10 * round_
                evil_seqs.update(range(seq - 5, seq + 1))
                # (a) the outsider: plain tcp/, no certificate
                outsider.put(cmd_all, _command("target", seq, "evil", position=EVIL))
                # (b) agent-2's key: command, mission, agent 3's pose and status
                mole.put(cmd_all, _sealed(compromised, _command("target", seq - 1,
                                                                position=EVIL), cmd_all))
                text = path.read_text().replace("max_accel: 3.0", "max_accel: 9.0")
                mole.put(mission_key, _sealed(compromised, _command(
                    "mission", seq - 2, mission_yaml=text, mission_hash=mission_text_hash(text)),
                    mission_key))
                mole.put(pose3, _sealed(compromised, encode_pose(forged), pose3))
                fake = Status(id=3, seq=2**53, stamp=time.time(), state="idle")
                mole.put(status3, _sealed(compromised, encode_status(fake), status3))
                # (b) on its own key: a relayed genuine pose of 3, a pose claiming id 3
                genuine3 = tap.genuine(pose3)
                assert genuine3, "no pose of agent 3 captured"
                mole.put(pose2, genuine3[-1])
                mole.put(pose2, _sealed(compromised, encode_pose(forged), pose2))
                # (e) heartbeat 2^53 signed by agent-2: denied; relayed on cmd/all
                beat = _sealed(compromised, _command("heartbeat", 2**53), cmd_all)
                mole.put(cmd_all, beat)
                tap.put(cmd_all, beat)
                # (f) the revoked agent-4
                ghost.put(cmd_all, _sealed(revoked_node, _command("target", seq - 3,
                                                                  position=EVIL), cmd_all))
                ghost.put(keys.pose_key(SWARM, 4), _sealed(revoked_node, encode_pose(
                    Pose(4, 1, time.time(), float(lat), float(lon), float(alt), (0.0, 0.0, 0.0))
                ), keys.pose_key(SWARM, 4)))
                time.sleep(1.0)
            # (c) replay at once: a genuine heartbeat and the shared-goal command
            heartbeat = tap.genuine(cmd_all, b'"heartbeat"')[-1]
            shared_goal = tap.genuine(cmd_all, b'"target"')[0]
            handouts = tap.genuine(mission_key)
            assert handouts, "no mission hand-out captured"
            handout = handouts[-1]
            tap.put(cmd_all, heartbeat)
            tap.put(cmd_all, shared_goal)
            # (d) one byte changed
            tap.put(mission_key, _tamper(handout))
            tap.put(cmd_all, _tamper(shared_goal))
            # (e) the ground key's 2^53 from another process: only that boot moves
            tap.put(cmd_all, _sealed(network, _command("heartbeat", 2**53), cmd_all))
            time.sleep(11.0)
            # (c) 11 s later: outside the stamp window
            tap.put(cmd_all, heartbeat)
            time.sleep(2.0)
            attacks_over = time.time()
            counted = {k: dict(v[-1].dropped) for k, v in tap.statuses().items()}
            code = ground.process.wait(150)
            statuses = tap.statuses()
    finally:
        group.stop_all()
    summary = json.loads((run / "summary.json").read_text())
    assert code == 0 and summary["outcome"] == "completed", summary
    assert summary["pairs_below_3m"] == 0 and summary["landed"] and summary["disarmed"]
    assert [s["name"] for s in summary["steps_fired"]] == ["shared goal", "after the attacks",
                                                           "land"]
    # The ground station's later commands were obeyed by everyone.
    later = [c for c in summary["commands"] if c["kind"] == "target" and c["own"]
             and c.get("fields", {}).get("position") == [6.0, 0.0, 10.0]]
    assert later and all(a["accepted"] for a in later[0]["acks"].values()), (
        [c.get("acks") for c in later], _held(tmp_path / "logs"))
    assert sorted(later[0]["acks"]) == ["1", "2", "3"], later
    assert later[0]["stamp"] > attacks_over, "the later command came before the attacks ended"
    # No attack command was ever acknowledged or targeted.
    for history in statuses.values():
        assert not [s for s in history if s.ack is not None and s.ack.seq in evil_seqs]
        assert not [s for s in history if s.target is not None
                    and math.dist(s.target, EVIL) < 1.0]
    # Every rejection that reached an agent, by reason, in its status.
    for agent_id in (1, 2, 3):
        dropped = counted[agent_id]
        for reason in ("cmd.replayed", "cmd.stale", "cmd.bad_signature", "cmd.wrong_signer",
                       "pose.wrong_signer", "pose.invalid"):
            assert dropped.get(reason, 0) >= 1, (agent_id, reason, dropped)
        # What the access control dropped inside Zenoh never arrived at all.
        never = ("unknown_signer", "revoked", "out_of_order", "unknown_id")
        assert not any(r in k for k in dropped for r in never), dropped
    # The ground station counts the same (poses; other processes' commands as cmd_*) and
    # records none of them: every command in its record is its own.
    for reason in ("wrong_signer", "invalid", "cmd_wrong_signer", "cmd_reflected",
                   "cmd_bad_signature", "cmd_stale"):
        assert summary["ground_dropped"].get(reason, 0) >= 1, (reason, summary["ground_dropped"])
    # (Entries that are not its own are only the agents' own events: a failsafe, or an error
    # an agent reported; never a command from another process.)
    assert all(c["own"] or c["kind"] in ("failsafe", "agent_error")
               for c in summary["commands"]), summary["commands"]
    # The ground station's record: genuine poses of 1..3 only, none near the forged place.
    with open(run / "trajectory.csv") as f:
        rows = [line.split(",") for line in f.read().splitlines()[1:]]
    assert {int(r[1]) for r in rows} == {1, 2, 3}
    closest = min(math.dist((float(r[2]), float(r[3])), FORGED[:2]) for r in rows)
    assert closest > 15.0, closest
    farthest = max(math.dist((float(r[2]), float(r[3])), (6.0, 4.0)) for r in rows)
    assert farthest < 15.0, farthest  # nobody flew towards EVIL (30, 30)
    assert_no_traceback(tmp_path)
