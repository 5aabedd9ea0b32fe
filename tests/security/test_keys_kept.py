"""Keys kept like keys: key directories 0700, keys opened without following links, and a
node that refuses a directory holding keys that are not its own (the master copy's
`ca.key`, another node's key) or trust files others may change (`keys export` makes a
node's own directory from the offline master copy)."""

from __future__ import annotations

import argparse
import os
import shutil
import stat
from pathlib import Path

import pytest

from tests.cli.invoke import assert_refused, invoke
from visswarm_fly.errors import InputError
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.security.keydir import KeyDir, load_private_key
from visswarm_fly.security.keyring import load_keyring, revoke
from visswarm_fly.security.node import load_node
from visswarm_fly.security.options import secure_or_insecure

from .conftest import NOW

SWARM = "kept"
NODE = "agent-2"


def mode_of(path: Path) -> int:
    return stat.S_IMODE(path.lstat().st_mode)


def by_hand(master: KeyDir, node: str, target: Path) -> Path:
    """A node's directory as an operator would copy it: ca.pem, every certificate, the
    node's own key (0700 / 0600 / 0644) -- what `keys export` writes."""
    target.mkdir(mode=0o700)
    target.chmod(0o700)
    for path in master.path.glob("*.pem"):
        shutil.copyfile(path, target / path.name)
        (target / path.name).chmod(0o644)
    shutil.copyfile(master.key(node), target / f"{node}.key")
    (target / f"{node}.key").chmod(0o600)
    return target


def start(keys_dir: Path, node: str = NODE) -> None:
    """What `agent` / `mission` do at start with `--keys keys_dir`."""
    args = argparse.Namespace(keys=keys_dir, insecure=False)
    secure_or_insecure(args, node, SWARM, ZenohSettings(listen=("tcp/127.0.0.1:1",)))


# ----------------------------------------------------------------- keys init


def test_keys_init_makes_the_directory_0700_and_the_keys_0600(tmp_path: Path) -> None:
    new = tmp_path / "new"
    assert invoke(["keys", "init", str(new), "--agents", "2"]).code == 0
    assert mode_of(new) == 0o700
    assert all(mode_of(key) == 0o600 for key in new.glob("*.key"))
    existing = tmp_path / "existing"
    existing.mkdir(mode=0o755)
    existing.chmod(0o755)
    assert invoke(["keys", "init", str(existing), "--agents", "1"]).code == 0
    assert mode_of(existing) == 0o700  # it holds the CA's key now


# ----------------------------------------------------------------- a node's directory


def test_a_node_starts_from_its_own_directory(keydir: KeyDir, tmp_path: Path) -> None:
    own = by_hand(keydir, NODE, tmp_path / "own")
    start(own)  # the positive control of every refusal below
    (own / "agent-2.zenoh.json5").write_text("{}")  # other files are none of its keys
    start(own)


def test_a_node_refuses_the_master_copy(keydir: KeyDir) -> None:
    with pytest.raises(InputError, match=r"ca\.key: the swarm CA's private key"):
        start(keydir.path)


def test_the_cli_refuses_the_master_copy_with_one_line(keydir: KeyDir) -> None:
    argv = ["mission", "status", "--wait", "0.5", "--swarm", SWARM, "--keys", str(keydir.path),
            "--zenoh-listen", "tcp/127.0.0.1:1"]
    line = assert_refused(invoke(argv), argv)
    assert "ca.key" in line and "ground" in line and "keys export" in line, line


@pytest.mark.parametrize(
    ("change", "named", "problem"),
    [
        (lambda d: d.chmod(0o770), "", "writable by group or others"),
        (lambda d: d.chmod(0o707), "", "writable by group or others"),
        (lambda d: shutil.copyfile(d.parent / "master" / "ca.key", d / "ca.key"), "ca.key",
         "the swarm CA's private key"),
        (lambda d: shutil.copyfile(d.parent / "master" / "agent-3.key", d / "agent-3.key"),
         "agent-3.key", "another node's private key"),
        (lambda d: shutil.copyfile(d.parent / "master" / "ground.key", d / "ground.key"),
         "ground.key", "another node's private key"),
        (lambda d: (d / "ca.pem").chmod(0o666), "ca.pem", "writable by group or others"),
        (lambda d: (d / "ground.pem").chmod(0o664), "ground.pem", "writable by group or others"),
        (lambda d: (d / "agent-2.pem").chmod(0o646), "agent-2.pem", "writable by group or others"),
    ],
    ids=["dir-group-writable", "dir-world-writable", "ca-key", "other-agent-key",
         "ground-key-on-agent", "ca-pem-writable", "ground-pem-writable", "own-pem-writable"],
)
def test_a_node_refuses_a_directory_that_is_not_kept(
    keydir: KeyDir, tmp_path: Path, change: object, named: str, problem: str
) -> None:
    shutil.copytree(keydir.path, tmp_path / "master")
    own = by_hand(KeyDir(tmp_path / "master"), NODE, tmp_path / "own")
    change(own)  # type: ignore[operator]
    with pytest.raises(InputError, match=problem) as refused:
        start(own)
    where = str(refused.value).split(": ")[0]
    assert where == str(own / named if named else own), refused.value
    assert "\n" not in str(refused.value)


def test_a_world_writable_revocation_list_is_refused(keydir: KeyDir, tmp_path: Path) -> None:
    shutil.copytree(keydir.path, tmp_path / "master")
    master = KeyDir(tmp_path / "master")
    revoke(master, ["agent-3"], NOW)
    own = by_hand(master, NODE, tmp_path / "own")
    shutil.copyfile(master.revocation_list, own / "revoked.crl")
    (own / "revoked.crl").chmod(0o644)
    start(own)
    (own / "revoked.crl").chmod(0o666)
    with pytest.raises(InputError, match=r"revoked\.crl: .*writable by group or others"):
        start(own)


@pytest.mark.parametrize("name", ["agent-2.key", "ca.pem", "ground.pem"])
def test_symlinked_keys_and_certificates_are_refused(
    keydir: KeyDir, tmp_path: Path, name: str
) -> None:
    own = by_hand(keydir, NODE, tmp_path / "own")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (own / name).rename(elsewhere / name)
    (own / name).symlink_to(elsewhere / name)
    with pytest.raises(InputError, match=rf"{name}: .*symbolic link"):
        start(own)


def test_private_keys_are_opened_without_following_links(keydir: KeyDir, tmp_path: Path) -> None:
    link = tmp_path / "agent-1.key"
    link.symlink_to(keydir.key("agent-1"))
    with pytest.raises(InputError, match=r"agent-1\.key: private key: .*symbolic link"):
        load_private_key(link)
    assert load_private_key(keydir.key("agent-1"))  # the file itself loads


def test_files_of_another_user_are_refused() -> None:
    from visswarm_fly.security.node import FileInfo, node_directory_problem

    me, other = 1000, 1001
    kept = FileInfo("", stat.S_IFDIR | 0o700, me)
    files = [FileInfo("ca.pem", stat.S_IFREG | 0o644, me),
             FileInfo("agent-2.pem", stat.S_IFREG | 0o644, me),
             FileInfo("agent-2.key", stat.S_IFREG | 0o600, me)]
    assert node_directory_problem(NODE, kept, files, me) is None
    found = node_directory_problem(NODE, kept, files, 0)  # root trusts no user's files
    assert found is not None and found[0] == "" and "owned by uid 1000" in found[1]
    root_owned = [FileInfo("ca.pem", stat.S_IFREG | 0o644, 0), *files[1:]]
    assert node_directory_problem(NODE, kept, root_owned, me) is None  # installed by root
    theirs = [FileInfo("ca.pem", stat.S_IFREG | 0o644, other), *files[1:]]
    found = node_directory_problem(NODE, kept, theirs, me)
    assert found is not None and found[0] == "ca.pem" and "owned by uid 1001" in found[1]
    their_dir = FileInfo("", stat.S_IFDIR | 0o700, other)
    found = node_directory_problem(NODE, their_dir, files, me)
    assert found is not None and found[0] == "" and "owned by uid 1001" in found[1]
    their_key = [*files[:2], FileInfo("agent-2.key", stat.S_IFREG | 0o600, other)]
    found = node_directory_problem(NODE, kept, their_key, me)
    assert found is not None and found[0] == "agent-2.key"


# ----------------------------------------------------------------- keys export


def test_keys_export_writes_only_what_the_node_needs(keydir: KeyDir, tmp_path: Path) -> None:
    out = tmp_path / "drone-2"
    argv = ["keys", "export", str(keydir.path), "--node", NODE, "--out", str(out)]
    assert invoke(argv).code == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["agent-1.pem", "agent-2.key", "agent-2.pem", "agent-3.pem", "ca.pem",
                     "ground.pem"]
    assert mode_of(out) == 0o700 and mode_of(out / "agent-2.key") == 0o600
    assert all(mode_of(p) & 0o022 == 0 for p in out.iterdir())
    start(out)  # a node starts from it
    node = load_node(out, NODE, SWARM, NOW)
    assert set(node.guard.keyring.keys) == {"ground", "agent-1", "agent-2", "agent-3"}
    again = assert_refused(invoke(argv), argv)  # never over an existing directory's files
    assert str(out) in again


def test_keys_export_refusals(keydir: KeyDir, tmp_path: Path) -> None:
    master = str(keydir.path)
    cases = [
        (["keys", "export", master, "--node", "agent-9", "--out", str(tmp_path / "a")],
         "no certificate for agent-9"),
        (["keys", "export", master, "--node", "pilot", "--out", str(tmp_path / "b")],
         "--node: node 'pilot'"),
        (["keys", "export", str(tmp_path / "c"), "--node", NODE, "--out", str(tmp_path / "d")],
         "ca.pem"),
    ]
    for argv, problem in cases:
        assert problem in assert_refused(invoke(argv), argv)
    assert not (tmp_path / "a").exists() and not (tmp_path / "d").exists()


def test_revocation_on_the_master_copy_reaches_the_ground_by_the_copied_list(
    keydir: KeyDir, tmp_path: Path
) -> None:
    shutil.copytree(keydir.path, tmp_path / "master")
    master = KeyDir(tmp_path / "master")
    ground = tmp_path / "ground"
    assert invoke(["keys", "export", str(master.path), "--node", "ground",
                   "--out", str(ground)]).code == 0
    assert invoke(["keys", "revoke", str(master.path), "--ids", "3"]).code == 0
    shutil.copy(master.revocation_list, ground / "revoked.crl")  # the operator's copy
    start(ground, "ground")
    assert load_keyring(KeyDir(ground), NOW).revoked == {"agent-3"}
    # a revoked node's directory is not exported (re-issue it with `keys add` first)
    argv = ["keys", "export", str(master.path), "--node", "agent-3", "--out", str(tmp_path / "x")]
    assert "revoked" in assert_refused(invoke(argv), argv)
    exported = tmp_path / "agent-1"
    assert invoke(["keys", "export", str(master.path), "--node", "agent-1",
                   "--out", str(exported)]).code == 0
    assert (exported / "revoked.crl").read_bytes() == master.revocation_list.read_bytes()
    assert os.stat(exported / "revoked.crl").st_mode & 0o022 == 0
