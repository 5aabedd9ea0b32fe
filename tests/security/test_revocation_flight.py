"""`keys revoke` while a secured swarm flies: the ground station hands the list out and
everyone refuses the revoked agent from then on, with real processes on loopback.

One flight: the SITL stub (3 vehicles), agents 1..3 and `mission run`, all with `--keys`
on the same key directory. Once the swarm flies towards its goal, from this test process:

1. a revocation list that names agents 1 and 3, signed with the GROUND's key (a stolen
   ground key) and put on the crl key by a session with the ground's certificate: the
   agents refuse it (`crl.bad_signature`) and keep seeing each other;
1b. agent 2's key stolen and in use: a second process (this test, with agent 2's key and
   certificate from the master copy) speaks as agent 2 at 10 Hz from where agent 2 is not:
   agents 1 and 3 report the key in use twice within 1 s of its first pose (their own
   statuses' stamps), the station's log says so with the command that revokes it;
2. `visswarm-fly keys revoke DIR --ids 2` (the real CLI): within a few seconds the ground
   station hands out the new list, agents 1 and 3 drop agent 2's poses, both speakers'
   (`pose.revoked` rises in their statuses) and the station's record stops taking them;
   agent 2 itself lands (its own key is revoked; it held since it heard its own id from
   another process) and, once down and disarmed, leaves with exit status 2;
3. the station keeps re-putting the list at 1 Hz, a replay of it changes nothing, the
   others keep flying and seeing each other; then the ground is SIGTERMed: they land.

Agent 2's real positions come from this test's own tap, which never takes the list (the
second speaker's poses left out): no pair, agent 2 included, comes closer than 3 m.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tests.ground.flight_logs import assert_no_traceback
from tests.ports import SECURED_FLIGHTS, free_port_block
from tests.security.test_attacks import Tap, _taps
from tests.security.test_revocations import forged_list
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.geodesy import enu_to_geodetic, geodetic_to_enu
from visswarm_fly.fadar.message_decoding import decode_pose
from visswarm_fly.fadar.messages import MessageError, Pose, Status, encode_pose
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.launch.ports import SITL_LISTEN_OFFSET, zenoh_args
from visswarm_fly.launch.processes import ProcessGroup
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.security.keydir import DEFAULT_HOSTS, KeyDir, init_keydir

pytestmark = [pytest.mark.integration, pytest.mark.slow]

SWARM = "revoking"
SOON = 30.0  # s: "within a few seconds", generous on a loaded 2-core machine
MISSION = {
    "name": "revocation-in-flight",
    "swarm": {"agents": 3, "radius": 0.5,
              "start": {"positions": [[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [12.0, 0.0, 10.0]]}},
    "origin": {"lat": 50.0764, "lon": 14.4180, "alt": 300.0},
    "controller": {"response": "planar", "s_att": 3.0, "s_vis": 10.0, "drag": 0.75,
                   "target": {"kp": 0.2, "ki": 0.0, "kd": 0.9, "max": 1.0}},
    # the shipped timeouts; a secured agent takes no mission without a geofence
    "flight": {"takeoff_altitude": 10.0, "max_speed": 3.0, "max_accel": 3.0,
               "geofence": {"min": [-60.0, -60.0, -1.0], "max": [60.0, 60.0, 30.0]}},
    # away from where agent 2 will come down: the others no longer see it
    "steps": [
        {"at": 0.0, "name": "away", "target": {"agents": "all", "position": [6.0, -30.0, 10.0]}},
        {"at": 120.0, "name": "land", "land": {"agents": "all"}},
    ],
}


def _latest(tap: Tap, agent_id: int) -> Status | None:
    history = tap.statuses().get(agent_id, [])
    return history[-1] if history else None


def _until(predicate: Any, timeout: float, what: str, alive: list[Any]) -> float:
    """Wait for `predicate()`; the seconds it took. Fails at the timeout or when one of
    the `alive` processes ended."""
    start = time.monotonic()
    while not predicate():
        for child in alive:
            assert child.running, f"{child.name} ended while waiting for {what}"
        assert time.monotonic() - start < timeout, f"timed out after {timeout:g} s: {what}"
        time.sleep(0.2)
    return time.monotonic() - start


def _tracks(
    tap: Tap, origin: Any, phantom: set[bytes]
) -> dict[int, list[tuple[float, np.ndarray]]]:
    """Every agent's genuine poses the tap captured but those in `phantom` (the second
    speaker's): id -> [(stamp, ENU position)]. (Read out of the envelopes signed by agent-K
    on pose/K, which only agent-K may put: the envelopes are checked where it matters, in
    the agents and the station.)"""
    tracks: dict[int, list[tuple[float, np.ndarray]]] = {}
    for k in (1, 2, 3):
        for data in tap.genuine(keys.pose_key(SWARM, k)):
            if data in phantom:
                continue
            try:
                pose = decode_pose(data[5 + data[4] + 24 : -64])  # envelope.py's layout
            except MessageError:
                continue
            enu = geodetic_to_enu(pose.lat, pose.lon, pose.alt, origin)
            tracks.setdefault(k, []).append((pose.stamp, np.asarray(enu, dtype=float)))
    return tracks


class Phantom:
    """A second process speaking as agent 2 with its stolen key: poses at 10 Hz from `at`
    (m ENU) on a session with agent 2's certificate, until `stop()`."""

    def __init__(self, tap: Tap, origin: Any, at: tuple[float, float, float]) -> None:
        self.tap, self.origin, self.at = tap, origin, at
        self.first: float | None = None  # unix s of its first pose
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._speak, daemon=True)
        self._thread.start()

    def _speak(self) -> None:
        assert self.tap.node is not None
        key = keys.pose_key(SWARM, 2)
        lat, lon, alt = (float(c) for c in enu_to_geodetic(np.array(self.at), self.origin))
        seq = 0
        while not self._stop.is_set():
            stamp = time.time()
            pose = Pose(id=2, seq=seq, stamp=stamp, lat=lat, lon=lon, alt=alt,
                        vel_ned=(0.0, 0.0, 0.0), fix_type=6, state="swarm")
            self.tap.put(key, self.tap.node.sealer.seal(encode_pose(pose), stamp, key))
            if self.first is None:
                self.first = stamp
            seq += 1
            self._stop.wait(0.1)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)


def _closest(tracks: dict[int, list[tuple[float, np.ndarray]]]) -> float:
    """The smallest distance between two agents' poses stamped within 0.15 s, m."""
    best = math.inf
    for a, b in ((1, 2), (1, 3), (2, 3)):
        other = tracks.get(b, [])
        stamps = np.asarray([s for s, _ in other])
        for stamp, position in tracks.get(a, []):
            if not len(stamps):
                break
            i = int(np.argmin(np.abs(stamps - stamp)))
            if abs(stamps[i] - stamp) < 0.15:
                best = min(best, float(np.linalg.norm(position - other[i][1])))
    return best


@pytest.fixture
def swarm_keys(tmp_path: Path) -> Path:
    """The offline master copy (`keys revoke` runs on it)."""
    path = tmp_path / "keys"
    init_keydir(path, [1, 2, 3], DEFAULT_HOSTS, dt.datetime.now(dt.UTC), 30)
    return path


def own_keys(swarm_keys: Path, tmp_path: Path) -> dict[str, Path]:
    """Each node's own key directory (`keys export`), what the real nodes run on."""
    from visswarm_fly.security.node import export_node

    nodes = ("ground", "agent-1", "agent-2", "agent-3")
    return {n: export_node(swarm_keys, n, tmp_path / "node-keys" / n).path for n in nodes}


@pytest.mark.timeout(400)
def test_a_revocation_handed_out_in_flight_shuts_the_revoked_agent_out(
    tmp_path: Path, swarm_keys: Path
) -> None:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION))
    mission = load_mission(path)
    mav = free_port_block(SITL_LISTEN_OFFSET + 3, *SECURED_FLIGHTS)
    zen = free_port_block(5, *SECURED_FLIGHTS)
    everyone = tuple(f"tcp/127.0.0.1:{zen + k}" for k in range(4))
    from visswarm_fly.security.node import load_node

    network = load_node(swarm_keys, "ground", SWARM)  # the tap: never takes the list
    own = own_keys(swarm_keys, tmp_path)
    group = ProcessGroup(tmp_path / "logs")
    run = tmp_path / "run"
    phantom: Phantom | None = None
    try:
        group.start("sitl", ["sitl", "--count", "3", "--base-port", str(mav)])
        agents = {}
        for k in (1, 2, 3):
            agents[k] = group.start(f"agent-{k}", [
                "agent", "--id", str(k), "--connect", f"udpin://0.0.0.0:{mav + k - 1}",
                "--swarm", SWARM, "--log-dir", str(tmp_path / "logs" / f"agent-{k}"),
                *zenoh_args(zen, k, 3, own[f"agent-{k}"])])
        tap = Tap(network.zenoh_settings(ZenohSettings(connect=everyone)), network)
        with _taps(tap):
            tap.capture(keys.pose_all(SWARM))
            tap.capture(keys.status_all(SWARM))
            tap.capture(keys.crl_key(SWARM))
            ground = group.start("ground", [
                "mission", "run", str(path), "--out", str(run), "--swarm", SWARM,
                "--ready-timeout", "90", *zenoh_args(zen, 0, 3, own["ground"])])
            log = run / "ground.log"
            flying = [ground, *agents.values()]
            _until(lambda: log.exists() and "agent 3: target from ground accepted"
                   in log.read_text(), 180.0, "the swarm flying to its goal", flying)

            # 1. a stolen ground key cannot revoke anybody
            forged = forged_list(KeyDir(swarm_keys), "ground", 99, ["agent-1", "agent-3"],
                                 dt.datetime.now(dt.UTC))
            for _ in range(3):
                tap.put(keys.crl_key(SWARM), forged)
                time.sleep(0.5)
            refused = lambda: all(  # noqa: E731
                (s := _latest(tap, k)) is not None and s.dropped.get("crl.bad_signature", 0) >= 1
                for k in (1, 2, 3)
            )
            _until(refused, SOON, "the forged list refused by every agent", flying)

            # 1b. agent 2's key stolen and in use (from the master copy: a second boot)
            thief = load_node(swarm_keys, "agent-2", SWARM)
            stolen = Tap(thief.zenoh_settings(ZenohSettings(connect=everyone)), thief)
            phantom = Phantom(stolen, mission.origin, (30.0, 0.0, 10.0))
            reported = lambda: all(  # noqa: E731
                (s := _latest(tap, k)) is not None and 2 in s.compromised for k in (1, 3))
            _until(reported, SOON, "agents 1 and 3 reporting agent 2's key twice", flying)
            assert phantom.first is not None
            found = {k: min(s.stamp for s in tap.statuses()[k] if 2 in s.compromised)
                     - phantom.first for k in (1, 3)}
            assert all(d <= 1.0 for d in found.values()), found
            _until(lambda: "COMPROMISED KEY" in log.read_text(), SOON,
                   "the station saying agent 2's key is in use twice", flying)
            assert "keys revoke DIR --ids 2" in log.read_text()

            # 2. the operator revokes agent 2 while it flies (on the master copy) and
            # copies the list into the ground station's directory (a whole file at once)
            done = subprocess.run(
                [sys.executable, "-m", "visswarm_fly.cli", "keys", "revoke", str(swarm_keys),
                 "--ids", "2"], capture_output=True, text=True, timeout=60,
            )
            assert done.returncode == 0, done.stderr
            copied = own["ground"] / "revoked.crl.new"
            copied.write_bytes(KeyDir(swarm_keys).revocation_list.read_bytes())
            copied.replace(own["ground"] / "revoked.crl")
            others = [ground, agents[1], agents[3]]
            dropping = lambda: all(  # noqa: E731
                (s := _latest(tap, k)) is not None and s.dropped.get("pose.revoked", 0) >= 5
                for k in (1, 3)
            )
            took = _until(dropping, SOON, "agents 1 and 3 dropping agent 2's poses", others)
            assert "revocation list 0" in log.read_text()
            # agent 2 reacts to its own revocation: it lands (then leaves, exit 2)
            landing = lambda: (s := _latest(tap, 2)) is not None and s.state in (  # noqa: E731
                "landing", "idle")
            _until(landing, SOON, "agent 2 landing on its own revocation", others)
            # 3. the station re-puts the list at 1 Hz; a replay of it changes nothing
            def handed_out() -> list[bytes]:
                with tap.lock:
                    return [d for d in tap.raw.get(keys.crl_key(SWARM), []) if d not in tap.sent]

            _until(lambda: len(handed_out()) >= 3, SOON, "the list put again", others)
            assert len(set(handed_out())) == 1  # the same list every time
            tap.put(keys.crl_key(SWARM), handed_out()[0])
            time.sleep(5.0)  # the others keep flying; the station keeps recording them
            phantom.stop()
            for k, other in ((1, 3), (3, 1)):
                recent = tap.statuses()[k][-4:]
                assert all(s.in_air for s in recent), recent
                assert all(2 not in s.neighbours for s in recent), recent  # forgotten
                assert any(other in s.neighbours for s in recent), f"{k} lost {other}"
            group.signal(ground, signal.SIGTERM)
            code = ground.process.wait(60)
            down = lambda: all(  # noqa: E731
                (s := _latest(tap, k)) is not None and s.state == "idle" and not s.armed
                for k in (1, 3)
            )
            try:
                _until(down, 120.0, "agents 1 and 3 landed and disarmed", [agents[1], agents[3]])
            except AssertionError as failed:  # say what they were doing instead
                last = {k: (s.state, s.armed, s.in_air, s.reason, s.last_error)
                        for k in (1, 3) if (s := _latest(tap, k)) is not None}
                raise AssertionError(f"{failed}; last statuses {last}") from None
            assert agents[2].process.wait(120) == 2
            counted = {k: dict(s.dropped) for k in (1, 3) if (s := _latest(tap, k))}
            tracks = _tracks(tap, mission.origin, stolen.sent)
    finally:
        if phantom is not None:
            phantom.stop()
            stolen.close()
        group.stop_all()
    print(f"agents 1 and 3 reported agent 2's key in use twice {found} s after the second "
          f"speaker's first pose; dropped agent 2's poses {took:.1f} s after `keys revoke`")
    summary = json.loads((run / "summary.json").read_text())
    assert code == 3 and summary["outcome"] == "aborted" and summary["interrupted"], code
    # the station dropped agent 2's poses and statuses as revoked ...
    assert summary["ground_dropped"].get("revoked", 0) >= 20, summary["ground_dropped"]
    # ... and its record stopped taking agent 2's poses while the others' went on
    with open(run / "trajectory.csv") as f:
        rows = [line.split(",") for line in f.read().splitlines()[1:]]
    last = {k: max(float(r[0]) for r in rows if int(r[1]) == k) for k in (1, 2, 3)}
    assert last[2] < min(last[1], last[3]) - 4.0, last
    # nothing but the forged list was refused as a list; the agents counted by reason
    for k, dropped in counted.items():
        assert dropped.get("crl.bad_signature", 0) >= 1 and dropped["pose.revoked"] >= 5, k
        assert not any(key.startswith("crl.") and key != "crl.bad_signature" for key in dropped)
    # agent 2 held when it heard its own id from the second speaker, landed when its key
    # was revoked, and leaves naming the first of the two
    agent2_log = (tmp_path / "logs" / "agent-2.log").read_text()
    assert "--id: another process flies with id 2" in agent2_log
    events = [json.loads(line)["event"] for f in (tmp_path / "logs" / "agent-2").glob("*.jsonl")
              for line in f.read_text().splitlines()]
    assert events.index("duplicate_id") < events.index("revoked"), events
    # safety with agent 2's real track (the tap's own poses): no pair below 3 m
    assert set(tracks) == {1, 2, 3}
    assert _closest(tracks) > 3.0
    assert_no_traceback(tmp_path)


@pytest.mark.timeout(200)
def test_an_agent_waiting_for_its_mission_leaves_when_its_key_is_revoked(
    tmp_path: Path, swarm_keys: Path
) -> None:
    from visswarm_fly.security.keyring import revoke
    from visswarm_fly.security.node import load_node

    zen = free_port_block(5, *SECURED_FLIGHTS)
    group = ProcessGroup(tmp_path / "logs")
    network = load_node(swarm_keys, "ground", SWARM)
    agent2 = own_keys(swarm_keys, tmp_path)["agent-2"]
    try:
        agent = group.start("agent-2", [
            "agent", "--id", "2", "--connect", "udpin://127.0.0.1:1", "--swarm", SWARM,
            "--log-dir", str(tmp_path / "logs" / "agent-2"),
            *zenoh_args(zen, 2, 3, agent2)])
        tap = Tap(network.zenoh_settings(ZenohSettings(connect=(f"tcp/127.0.0.1:{zen + 2}",))),
                  network)
        with _taps(tap):
            tap.capture(keys.status_all(SWARM))
            _until(lambda: _latest(tap, 2) is not None, 90.0, "agent 2 waiting", [agent])
            assert _latest(tap, 2).reason == "no mission"  # type: ignore[union-attr]
            revoke(KeyDir(swarm_keys), ["agent-2"], dt.datetime.now(dt.UTC))
            listed = KeyDir(swarm_keys).revocation_list.read_bytes()  # PEM, as the file is
            deadline = time.monotonic() + 60.0
            while agent.running and time.monotonic() < deadline:
                tap.put(keys.crl_key(SWARM), listed)
                time.sleep(1.0)
            code = agent.process.wait(30)
    finally:
        group.stop_all()
    assert code == 2
    log = (tmp_path / "logs" / "agent-2.log").read_text()
    assert "visswarm-fly agent: --keys: this agent's key (agent-2) is revoked" in log
    assert_no_traceback(tmp_path)
