"""A node's keys loaded at start, who signs which key, and the guard end to end."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from visswarm_fly.errors import InputError
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.fadar.session import loopback_settings
from visswarm_fly.security.keydir import KeyDir
from visswarm_fly.security.keyring import revoke
from visswarm_fly.security.node import load_node, signer_for

from .conftest import NOW

T = NOW.timestamp()
S = "sw"


def test_signer_for_each_key() -> None:
    assert signer_for(keys.pose_key(S, 3), S) == "agent-3"
    assert signer_for(keys.status_key(S, 12), S) == "agent-12"
    assert signer_for(keys.cmd_key(S, 3), S) == "ground"
    assert signer_for(keys.cmd_key(S, keys.ALL), S) == "ground"
    assert signer_for(keys.mission_key(S), S) == "ground"
    for bad in (keys.pose_key("other", 3), "visswarm/sw/pose/0", "visswarm/sw/alive/3", "x"):
        with pytest.raises(MessageError):
            signer_for(bad, S)


def reason(call: object, *args: object) -> str:
    with pytest.raises(MessageError) as caught:
        call(*args)  # type: ignore[operator]
    return caught.value.reason


def test_sealed_by_one_node_opened_by_another(keydir: KeyDir) -> None:
    ground = load_node(keydir.path, "ground", S, NOW)
    agent2 = load_node(keydir.path, "agent-2", S, NOW)
    agent3 = load_node(keydir.path, "agent-3", S, NOW)
    cmd_all, pose3 = keys.cmd_key(S, keys.ALL), keys.pose_key(S, 3)
    land = ground.sealer.seal(b"land", T, cmd_all)
    assert agent3.guard.open(cmd_all, land, T) == b"land"
    assert reason(agent3.guard.open, cmd_all, land, T + 1) == "replayed"
    assert reason(agent3.guard.open, keys.cmd_key(S, 3), land, T) == "bad_signature"  # moved
    forged_cmd = agent2.sealer.seal(b"land", T, cmd_all)  # the compromised agent-2 commands
    assert reason(agent3.guard.open, cmd_all, forged_cmd, T) == "wrong_signer"
    forged_pose = agent2.sealer.seal(b"pose", T, pose3)  # ... or speaks for agent 3
    assert reason(ground.guard.open, pose3, forged_pose, T) == "wrong_signer"
    assert ground.guard.open(pose3, agent3.sealer.seal(b"pose", T, pose3), T) == b"pose"
    # the ground station restarts: a new boot, sequence from 0 again, accepted at once
    restarted = load_node(keydir.path, "ground", S, NOW)
    assert restarted.sealer.boot_id != ground.sealer.boot_id
    assert agent3.guard.open(cmd_all, restarted.sealer.seal(b"hold", T + 1, cmd_all), T + 1)


def test_a_revocation_list_handed_out_later(keydir: KeyDir, tmp_path: Path) -> None:
    mine = KeyDir(tmp_path / "k")
    shutil.copytree(keydir.path, mine.path)
    ground = load_node(mine.path, "ground", S, NOW)
    agent2 = load_node(mine.path, "agent-2", S, NOW)
    pose2 = keys.pose_key(S, 2)
    ground.guard.open(pose2, agent2.sealer.seal(b"p", T, pose2), T)
    revoke(mine, ["agent-2"], NOW)
    ground.guard.apply_revocation_list(mine.revocation_list.read_bytes())
    assert reason(ground.guard.open, pose2, agent2.sealer.seal(b"p", T, pose2), T) == "revoked"
    with pytest.raises(InputError, match="agent-2 is revoked"):
        load_node(mine.path, "agent-2", S, NOW)


def test_refusals_at_start(keydir: KeyDir, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no certificate for agent-9"):
        load_node(keydir.path, "agent-9", S, NOW)
    with pytest.raises(InputError, match="is not 'ground'"):
        load_node(keydir.path, "pilot", S, NOW)
    mine = KeyDir(tmp_path / "k")
    shutil.copytree(keydir.path, mine.path)
    mine.key("agent-1").chmod(0o644)
    with pytest.raises(InputError, match="lets others read"):
        load_node(mine.path, "agent-1", S, NOW)
    mine.key("agent-1").unlink()
    shutil.copy(mine.key("agent-2"), mine.key("agent-1"))  # someone else's key
    with pytest.raises(InputError, match=r"agent-1\.key: not the key of"):
        load_node(mine.path, "agent-1", S, NOW)


def test_zenoh_settings_keep_the_loopback_layout_on_tls(keydir: KeyDir) -> None:
    node = load_node(keydir.path, "agent-2", S, NOW)
    settings = node.zenoh_settings(loopback_settings(47000, 2, 3))
    assert settings.listen == ("tls/127.0.0.1:47002",)
    assert settings.connect == tuple(f"tls/127.0.0.1:{47000 + k}" for k in (0, 1, 3))


def test_a_drones_directory_is_enough(keydir: KeyDir, tmp_path: Path) -> None:
    """What docs/flight.md puts on drone 3: ca.pem, every certificate, its own key only."""
    drone = KeyDir(tmp_path / "drone")
    drone.path.mkdir()
    for pem in keydir.path.glob("*.pem"):
        shutil.copy(pem, drone.path / pem.name)
    shutil.copy(keydir.key("agent-3"), drone.key("agent-3"))
    node = load_node(drone.path, "agent-3", S, NOW)
    assert set(node.guard.keyring.keys) == {"ground", "agent-1", "agent-2", "agent-3"}
    settings = node.zenoh_settings(loopback_settings(47000, 3, 3))
    assert (
        str(drone.key("agent-3").resolve()) in dict(settings.config_overrides)["transport/link/tls"]
    )
