"""Every ground command hands the revocation list out, and an agent keeps the newest it took.

- The one-shot commands (`mission status/target/release/land/abort/resume`) put the ground's
  `revoked.crl` on the crl key when they start, as `mission run` does every second: a
  running agent that only ever hears a `mission status` learns of the revocation.
- An agent keeps the newest list it accepted in its own key directory (`revoked.crl`: a
  temporary file in the same directory, then a rename; 0644; never through a link; never an
  older list over a newer one), and a restarted agent starts with it: the revoked peer is
  refused from its first second (its access control and its guard both leave it out), and
  its directory still passes `check_node_directory`.

The network tests run real agent processes, a real one-shot command and real Zenoh with TLS
on loopback (the session's `swarm_keys`; every directory an agent writes into is this
test's own export of it, never a shared one).
"""

from __future__ import annotations

import asyncio
import datetime as dt
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from tests.agent.harness import write_mission
from tests.ports import SECURITY, free_port_block
from tests.security.test_attacks import Tap
from tests.security.test_revocations import forged_list
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.geodesy import enu_to_geodetic
from visswarm_fly.fadar.messages import Pose, encode_pose
from visswarm_fly.fadar.session import loopback_settings
from visswarm_fly.launch.ports import SITL_LISTEN_OFFSET, zenoh_args
from visswarm_fly.launch.processes import ProcessGroup
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.security.keydir import KeyDir
from visswarm_fly.security.keyring import read_revocation_list, revoke
from visswarm_fly.security.node import SecureNode, check_node_directory, export_node, load_node
from visswarm_fly.security.revocations import RevocationFeed

from .conftest import NOW

SWARM = "handout"
SOON = 30.0  # s: generous on a loaded 2-core machine


def _master_copy(swarm_keys: Path, tmp_path: Path) -> KeyDir:
    """A copy of the session's master copy to revoke in (the same CA: its lists are valid
    for every node exported from `swarm_keys`, which is never revoked in)."""
    master = KeyDir(tmp_path / "master")
    shutil.copytree(swarm_keys, master.path)
    return master


def _list_number(path: Path, ca_dir: Path) -> int:
    from visswarm_fly.security.keydir import load_certificate

    return read_revocation_list(path.read_bytes(), load_certificate(ca_dir / "ca.pem")).number


def _events(log_dir: Path, name: str) -> list[dict[str, object]]:
    found = []
    for path in sorted(log_dir.glob("agent-*.jsonl")):
        for line in path.read_text(encoding="utf-8").splitlines():
            event = json.loads(line)
            if event["event"] == name:
                found.append(event)
    return found


def _until(predicate: Callable[[], bool], timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out after {timeout:g} s: {what}"
        time.sleep(0.2)


# ------------------------------------------------------------------------- one-shot commands


@pytest.mark.integration
@pytest.mark.timeout(240)
def test_a_one_shot_mission_status_hands_the_list_out_to_a_running_agent(
    tmp_path: Path, swarm_keys: Path
) -> None:
    master = _master_copy(swarm_keys, tmp_path)
    ground = export_node(swarm_keys, "ground", tmp_path / "ground").path
    agent1 = export_node(swarm_keys, "agent-1", tmp_path / "agent-1").path
    revoke(master, ["agent-2"], dt.datetime.now(dt.UTC))  # list 0, copied to the ground
    (ground / "revoked.crl").write_bytes(master.revocation_list.read_bytes())
    zen = free_port_block(2, *SECURITY)
    logs = tmp_path / "logs"
    group = ProcessGroup(logs)
    try:
        agent = group.start("agent-1", [
            "agent", "--id", "1", "--connect", "udpin://127.0.0.1:1", "--swarm", SWARM,
            "--log-dir", str(logs / "agent-1"), *zenoh_args(zen, 1, 1, agent1)])
        _until(lambda: bool(_events(logs / "agent-1", "waiting_for_mission")), 90.0,
               "agent 1 up, waiting for its mission")
        done = subprocess.run(
            [sys.executable, "-m", "visswarm_fly.cli", "mission", "status", "--wait", "8",
             "--swarm", SWARM, *zenoh_args(zen, 0, 1, ground)],
            capture_output=True, text=True, timeout=120,
        )
        assert done.returncode == 0, done.stdout + done.stderr  # agent 1 answered
        # The agent took the list while `mission status` ran (it has ended by now)
        taken = _events(logs / "agent-1", "revocation_list")
        assert [(e["number"], e["revoked"]) for e in taken] == [(0, ["agent-2"])], taken
        assert "revocation list 0" in done.stderr and "agent-2" in done.stderr, done.stderr
        assert agent.running
        # ... and keeps it in its own key directory, which it may still start from
        assert _list_number(agent1 / "revoked.crl", agent1) == 0
        check_node_directory(agent1, "agent-1")
    finally:
        group.stop_all()


# ------------------------------------------------------------------------- a restarted agent


@contextmanager
def _poses_of(node: SecureNode, agent_id: int, zen: int, origin: object) -> Iterator[None]:
    """Agent `agent_id` (played by this test with its real certificate and key) on the
    ground 12 m east per id, its pose put at 5 Hz; listening where its agent would."""
    tap = Tap(node.zenoh_settings(loopback_settings(zen, agent_id, 3)), node)
    stop = threading.Event()
    lat, lon, alt = (float(c) for c in enu_to_geodetic([12.0 * agent_id, 0.0, 0.0], origin))  # type: ignore[arg-type]

    def run() -> None:
        seq = 0
        key = keys.pose_key(SWARM, agent_id)
        while not stop.is_set():
            seq += 1
            pose = Pose(id=agent_id, seq=seq, stamp=time.time(), lat=lat, lon=lon, alt=alt,
                        vel_ned=(0.0, 0.0, 0.0), state="idle")
            tap.session.put(key, node.sealer.seal(encode_pose(pose), pose.stamp, key))
            stop.wait(0.2)

    thread = threading.Thread(target=run, name=f"poses-{agent_id}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(10.0)
        tap.close()


@pytest.mark.integration
@pytest.mark.timeout(400)
def test_an_agent_restarted_after_taking_a_list_starts_with_it(
    tmp_path: Path, swarm_keys: Path
) -> None:
    from visswarm_fly.sitl import Fleet

    master = _master_copy(swarm_keys, tmp_path)
    agent1 = export_node(swarm_keys, "agent-1", tmp_path / "agent-1").path
    revoke(master, ["agent-2"], dt.datetime.now(dt.UTC))
    listed = master.revocation_list.read_bytes()
    path = write_mission(tmp_path / "m.yaml", 3)
    origin = load_mission(path).origin
    mav = free_port_block(SITL_LISTEN_OFFSET + 1, *SECURITY)
    zen = free_port_block(4, *SECURITY)
    logs = tmp_path / "logs"
    group = ProcessGroup(logs)

    def agent(name: str) -> object:
        return group.start(name, [
            "agent", "--id", "1", "--connect", f"udpin://127.0.0.1:{mav}", "--swarm", SWARM,
            "--mission", str(path), "--log-dir", str(logs / name),
            *zenoh_args(zen, 1, 3, agent1)])

    ground_node = load_node(swarm_keys, "ground", SWARM)  # never takes the list
    ground = Tap(ground_node.zenoh_settings(loopback_settings(zen, 0, 3)), ground_node)
    try:
        ground.capture(keys.status_all(SWARM))
        with Fleet(count=1, base_port=mav), \
                _poses_of(load_node(swarm_keys, "agent-2", SWARM), 2, zen, origin), \
                _poses_of(load_node(swarm_keys, "agent-3", SWARM), 3, zen, origin):
            first = agent("agent-1")

            def latest() -> dict[int, float]:
                history = ground.statuses().get(1, [])
                return history[-1].neighbours if history else {}

            _until(lambda: {2, 3} <= set(latest()), 120.0, "agent 1 seeing agents 2 and 3")
            # The ground hands the list out (a session with the ground's certificate)
            deadline = time.monotonic() + SOON
            while 2 in latest() or not _events(logs / "agent-1", "revocation_list"):
                assert time.monotonic() < deadline, "agent 1 never took the list"
                ground.put(keys.crl_key(SWARM), listed)
                time.sleep(1.0)
            history = ground.statuses()[1]
            assert history[-1].dropped.get("pose.revoked", 0) >= 1, history[-1].dropped
            # Kept: a whole CA list, owner-only writable, the directory still a node's own
            kept = agent1 / "revoked.crl"
            assert _list_number(kept, agent1) == 0
            info = kept.lstat()
            assert stat.S_ISREG(info.st_mode) and stat.S_IMODE(info.st_mode) == 0o644
            assert info.st_uid == os.geteuid()
            assert sorted(p.name for p in agent1.iterdir() if p.name.startswith(".")) == []
            check_node_directory(agent1, "agent-1")
            group.signal(first, signal.SIGKILL)  # type: ignore[arg-type]  # a crash: the
            first.process.wait(30)  # type: ignore[attr-defined]  # list was kept when taken

            # Restarted (nothing hands the list out any more): it starts with its copy
            before = len(ground.statuses().get(1, []))
            again = agent("agent-1-again")
            _until(lambda: 3 in latest() and len(ground.statuses()[1]) > before + 10, 120.0,
                   "the restarted agent 1 seeing agent 3 for 5 s")
            assert again.running  # type: ignore[attr-defined]
            new_boot = ground.statuses()[1][before:]
            assert all(2 not in s.neighbours for s in new_boot), [s.neighbours for s in new_boot]
    finally:
        group.stop_all()
        ground.close()
    started = _events(logs / "agent-1-again", "start")
    assert started and not _events(logs / "agent-1-again", "revocation_list")


# ------------------------------------------------------------------------- the kept file


def _mine(keydir: KeyDir, tmp_path: Path, node: str = "agent-1") -> KeyDir:
    """Node `node`'s own directory, made from the module's master copy."""
    return KeyDir(export_node(keydir.path, node, tmp_path / node, NOW).path)


def _feed(node: SecureNode) -> tuple[RevocationFeed, asyncio.AbstractEventLoop]:
    loop = asyncio.new_event_loop()
    return RevocationFeed(None, SWARM, loop, node), loop


def test_the_newest_accepted_list_is_kept_and_loaded_at_the_next_start(
    keydir: KeyDir, tmp_path: Path
) -> None:
    master = KeyDir(tmp_path / "master")
    shutil.copytree(keydir.path, master.path)
    own = _mine(master, tmp_path)
    feed, loop = _feed(load_node(own.path, "agent-1", SWARM, NOW))
    try:
        revoke(master, ["agent-2"], NOW)
        list0 = master.revocation_list.read_bytes()
        revoke(master, ["agent-3"], NOW)
        list1 = master.revocation_list.read_bytes()
        assert feed.offer(forged_list(master, "ground", 7, ["agent-3"])) == frozenset()
        assert not own.revocation_list.exists()  # a refused list is never kept
        assert feed.offer(list1) == {"agent-2", "agent-3"}
        assert _list_number(own.revocation_list, own.path) == 1
        assert str(own.revocation_list) in feed.kept
        assert stat.S_IMODE(own.revocation_list.lstat().st_mode) == 0o644
        assert sorted(p.name for p in own.path.iterdir()) == sorted(
            ["ca.pem", "ground.pem", "agent-1.pem", "agent-2.pem", "agent-3.pem",
             "agent-1.key", "revoked.crl"])  # no temporary file left
        check_node_directory(own.path, "agent-1")
        assert feed.offer(list0) == frozenset()  # rolled back: refused, nothing written
        assert _list_number(own.revocation_list, own.path) == 1
    finally:
        loop.close()
    restarted = load_node(own.path, "agent-1", SWARM, NOW)
    assert restarted.guard.revocation_number == 1
    assert restarted.guard.keyring.revoked == {"agent-2", "agent-3"}


def test_a_newer_file_a_link_or_a_directory_it_cannot_write_are_left_alone(
    keydir: KeyDir, tmp_path: Path
) -> None:
    master = KeyDir(tmp_path / "master")
    shutil.copytree(keydir.path, master.path)
    newer, link, readonly = (_mine(master, tmp_path / d) for d in ("newer", "link", "ro"))
    revoke(master, ["agent-2"], NOW)
    list0 = master.revocation_list.read_bytes()
    revoke(master, ["agent-3"], NOW)
    list1 = master.revocation_list.read_bytes()

    # The file already holds a newer list (another process wrote it): never rolled back
    own = newer
    feed, loop = _feed(load_node(own.path, "agent-1", SWARM, NOW))
    try:
        own.revocation_list.write_bytes(list1)
        assert feed.offer(list0) == {"agent-2"}  # the guard held nothing: it takes list 0
        assert own.revocation_list.read_bytes() == list1 and "list 1" in feed.kept
    finally:
        loop.close()

    # A link put where the list goes: left alone (the next start refuses it), its target
    # untouched
    own = link
    feed, loop = _feed(load_node(own.path, "agent-1", SWARM, NOW))
    elsewhere = tmp_path / "elsewhere.crl"
    elsewhere.write_bytes(b"not a list")
    own.revocation_list.symlink_to(elsewhere)
    try:
        assert feed.offer(list0) == {"agent-2"}
        assert elsewhere.read_bytes() == b"not a list"
        assert "link" in feed.kept and own.revocation_list.is_symlink()  # left alone
    finally:
        loop.close()

    # A directory it may not write: said, nothing raised, the list still applied
    own = readonly
    node = load_node(own.path, "agent-1", SWARM, NOW)
    feed, loop = _feed(node)
    own.path.chmod(0o500)
    try:
        if os.geteuid() == 0:  # root writes anyway: a directory that is not there then
            shutil.rmtree(own.path)
        assert feed.offer(list0) == {"agent-2"}
        assert feed.kept.startswith("not kept"), feed.kept
        assert node.guard.keyring.revoked == {"agent-2"}
    finally:
        loop.close()
        if own.path.exists():
            own.path.chmod(0o700)
