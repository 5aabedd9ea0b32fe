"""One node's security at start: its keys loaded once, who must sign each key, the guard.

The integration point for the agent and the ground station:

    node = load_node(keys_dir, "agent-3", swarm)          # InputError -> exit 2
    session = open_session(node.zenoh_settings(loopback_settings(base, 3, n)))
    publisher.put(node.sealer.seal(encode_pose(pose), pose.stamp, key))
    ...
    payload = node.guard.open(key, data, time.time())     # MessageError(reason) -> count, drop
    pose = decode_pose(payload)

`signer_for(key, swarm)` is the message-level twin of the access control: pose/K and
status/K must be signed by `agent-K`; cmd/... and mission by `ground`.

A node's key directory (what `--keys DIR` names) is its own, made from the offline master
copy by `export_node` (`visswarm-fly keys export MASTER --node NODE --out DIR`): ca.pem,
every node's certificate, revoked.crl, and the node's own key only. A node refuses to start
(`check_node_directory`, in `options.secure_or_insecure`) from a directory others may
write, that holds the CA's key or another node's key, or whose trust files are links,
writable by others or owned by another user. `load_node` itself loads from any directory
with the node's key (tests and the in-process rehearsal play every node from one copy).
"""

from __future__ import annotations

import datetime as dt
import os
import stat
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from visswarm_fly.errors import InputError
from visswarm_fly.fadar import keys as key_space
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.security import envelope
from visswarm_fly.security.envelope import Sealer
from visswarm_fly.security.keydir import (
    CA,
    GROUND,
    KeyDir,
    agent_id_of,
    agent_name,
    load_private_key,
    write_private_key,
)
from visswarm_fly.security.keyring import (
    Keyring,
    check_in_force,
    load_keyring,
    read_revocation_list,
)
from visswarm_fly.security.replay import ReplayWindow
from visswarm_fly.security.zenoh_config import secure_settings


def signer_for(key: str, swarm: str) -> str:
    """The node that must have signed a message put on `key`; MessageError `invalid` if
    the key is none of the swarm's key space."""
    prefix = f"{key_space.ROOT}/{swarm}/"
    if key == key_space.mission_key(swarm) or key.startswith(prefix + "cmd/"):
        return GROUND
    for kind in ("pose", "status"):
        try:
            return agent_name(key_space.id_from_key(key, kind, swarm))
        except ValueError:
            continue
    raise MessageError("invalid", f"key {key[:80]!r} has no signer")


@dataclass
class Guard:
    """Opens every received envelope: signer for the key, keyring, one replay window."""

    keyring: Keyring
    swarm: str
    window: ReplayWindow = field(default_factory=ReplayWindow)

    def open(self, key: str, data: bytes, now: float) -> bytes:
        """The payload put on `key`, or MessageError with the reason to count (`now`: unix s;
        the signer's certificate must be valid then: `expired` otherwise)."""
        return envelope.open(data, self.keyring, signer_for(key, self.swarm), now, self.window, key)

    def apply_revocation_list(self, crl: bytes) -> frozenset[str]:
        """Take a received revocation list (DER or PEM) if the CA signed it and its CRL
        number is higher than the one held; returns the nodes it newly revokes (empty: the
        same list again, or one that revokes nobody new). MessageError `undecodable`,
        `bad_signature` (not the CA's), `invalid` (no number), `rolled_back` (an older
        number: a list never replaces a newer one)."""
        held = self.keyring.revocations.number
        received = read_revocation_list(crl, self.keyring.ca)
        if received.number < held:
            raise MessageError("rolled_back", f"list {received.number} after {held}")
        before = self.keyring.revoked
        self.keyring = self.keyring.with_revocation_list(crl)
        return self.keyring.revoked - before

    @property
    def revocation_number(self) -> int:
        """The CRL number of the revocation list held (-1: none)."""
        return self.keyring.revocations.number


@dataclass
class SecureNode:
    """Everything a node needs: its name, key directory, sealer (own key, fresh boot id)
    and guard (the keyring loaded once at start)."""

    name: str
    keydir: KeyDir
    swarm: str
    sealer: Sealer
    guard: Guard

    def zenoh_settings(self, settings: ZenohSettings, verify_names: bool = True) -> ZenohSettings:
        """`settings` on TLS with mutual auth and the swarm's access control."""
        return secure_settings(settings, self.keydir, self.name, self.swarm, verify_names)


def load_node(
    keys_dir: Path | str,
    node: str,
    swarm: str = key_space.DEFAULT_SWARM,
    now: dt.datetime | None = None,
    window: ReplayWindow | None = None,
) -> SecureNode:
    """Load node `node`'s keys from `keys_dir` at `now` (default: the host's clock);
    InputError (one line, exit 2) for a missing or readable key, a certificate the CA did
    not issue, an unknown or revoked node, or one whose certificate is not valid now."""
    try:
        agent_id_of(node)
    except ValueError as error:
        raise InputError(f"{keys_dir}: {error}") from None
    keydir = KeyDir(Path(keys_dir))
    now = now or dt.datetime.now(dt.UTC)
    keyring = load_keyring(keydir, now)
    check_in_force(keyring, keydir, node, now)
    private_key = load_private_key(keydir.key(node))
    if private_key.public_key() != keyring.keys[node]:
        raise InputError(f"{keydir.key(node)}: not the key of {keydir.cert(node)}")
    guard = Guard(keyring, key_space.check_swarm(swarm), window or ReplayWindow())
    return SecureNode(node, keydir, swarm, Sealer(node, private_key), guard)


# ---------------------------------------------------------------------------- a node's directory

WRITABLE_BY_OTHERS = stat.S_IWGRP | stat.S_IWOTH
EXPORT = "visswarm-fly keys export MASTER --node {node} --out DIR"


@dataclass(frozen=True)
class FileInfo:
    """What `lstat` says of one entry of a key directory (`name` "": the directory)."""

    name: str
    mode: int  # st_mode
    uid: int  # st_uid


def _is_node(stem: str) -> bool:
    try:
        agent_id_of(stem)
    except ValueError:
        return False
    return True


def _trusted(name: str, node: str) -> bool:
    """A file the node trusts: ca.pem, a node's certificate, revoked.crl, its own key."""
    stem, _, ext = name.rpartition(".")
    return name in (f"{CA}.pem", "revoked.crl", f"{node}.key") or (ext == "pem" and _is_node(stem))


def _owner_problem(info: FileInfo, uid: int) -> str | None:
    if info.uid in (uid, 0):  # this user's, or installed by root
        return None
    return f"owned by uid {info.uid}, not by this user (uid {uid}) or root"


def _key_problem(name: str, node: str) -> str | None:
    """Why a private key `name` must not be in `node`'s directory (None: its own)."""
    if name == f"{CA}.key":
        return (
            f"the swarm CA's private key: it stays on the offline master copy, never in"
            f" {node}'s key directory (make that with `{EXPORT.format(node=node)}`)"
        )
    if not name.endswith(".key") or name == f"{node}.key":
        return None
    stem = name.removesuffix(".key")
    whose = f"another node's private key ({stem})" if _is_node(stem) else "a private key"
    return f"{whose}: {node}'s key directory holds its own key only (`{EXPORT.format(node=node)}`)"


def node_directory_problem(
    node: str, directory: FileInfo, files: Sequence[FileInfo], uid: int
) -> tuple[str, str] | None:
    """The first reason node `node` (running as `uid`) must not start from this key
    directory, as (file name, "" for the directory itself; problem), or None: it is
    group/other-writable or another user's; it holds the CA's key or a key not the node's;
    a trust file (`_trusted`) is a link, not a regular file, another user's, or
    group/other-writable."""
    problem = _owner_problem(directory, uid)
    if problem is None and directory.mode & WRITABLE_BY_OTHERS:
        problem = (
            f"key directory: mode {stat.S_IMODE(directory.mode):04o}: writable by group or"
            " others (chmod 700)"
        )
    if problem is not None:
        return "", problem
    ordered = sorted(files, key=lambda f: (f.name != f"{CA}.key", f.name))  # the CA's first
    for info in ordered:
        problem = _key_problem(info.name, node)
        if problem is not None:
            return info.name, problem
    for info in ordered:
        if not _trusted(info.name, node):
            continue
        if stat.S_ISLNK(info.mode):
            problem = "a symbolic link (put the file itself in the node's key directory)"
        elif not stat.S_ISREG(info.mode):
            problem = "not a regular file"
        elif (problem := _owner_problem(info, uid)) is None and info.mode & WRITABLE_BY_OTHERS:
            problem = (
                f"mode {stat.S_IMODE(info.mode):04o}: writable by group or others, who could"
                " swap what this node trusts (chmod 644)"
            )
        if problem is not None:
            return info.name, problem
    return None


def check_node_directory(keys_dir: Path | str, node: str) -> None:
    """InputError (one line naming the file and the problem) unless `keys_dir` is kept as
    node `node`'s own key directory (`node_directory_problem`)."""
    path = Path(keys_dir)
    try:
        info = path.stat()  # --keys may name a link to the directory itself
        with os.scandir(path) as entries:
            files = [
                FileInfo(e.name, (s := e.stat(follow_symlinks=False)).st_mode, s.st_uid)
                for e in entries
            ]
    except OSError as error:
        raise InputError(f"{path}: key directory: {error.strerror}") from None
    found = node_directory_problem(node, FileInfo("", info.st_mode, info.st_uid), files,
                                   os.geteuid())
    if found is not None:
        name, problem = found
        raise InputError(f"{path / name if name else path}: {problem}")


def export_node(
    master: Path | str, node: str, out: Path | str, now: dt.datetime | None = None
) -> KeyDir:
    """Node `node`'s own key directory at `out`, made from the master copy `master`: the
    CA's certificate, every node's certificate, revoked.crl (if any) and `node`'s key
    alone (never ca.key, never another node's key). `out` is made mode 0700 (it must not
    exist, or be empty), the key 0600, the rest 0644. InputError (nothing written) for an
    unknown or revoked node, one whose certificate is not valid at `now`, a bad master
    copy, or an `out` with files in it."""
    try:
        agent_id_of(node)
    except ValueError as error:
        raise InputError(f"--node: {error}") from None
    source, target = KeyDir(Path(master)), KeyDir(Path(out))
    now = now or dt.datetime.now(dt.UTC)
    keyring = load_keyring(source, now)
    check_in_force(keyring, source, node, now)
    private_key = load_private_key(source.key(node))
    if private_key.public_key() != keyring.keys[node]:
        raise InputError(f"{source.key(node)}: not the key of {source.cert(node)}")
    if target.path.exists() and (not target.path.is_dir() or any(target.path.iterdir())):
        raise InputError(f"{target.path}: --out: exists and is not an empty directory")
    target.path.mkdir(mode=0o700, parents=True, exist_ok=True)
    target.path.chmod(0o700)
    public = [source.ca_cert, *(source.cert(n) for n in source.nodes())]
    if source.revocation_list.exists():
        public.append(source.revocation_list)
    for path in public:
        copy = target.path / path.name
        copy.write_bytes(path.read_bytes())
        copy.chmod(0o644)
    write_private_key(target.key(node), private_key)
    return target
