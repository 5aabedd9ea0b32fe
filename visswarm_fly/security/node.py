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
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field
from pathlib import Path

from visswarm_fly.errors import InputError
from visswarm_fly.fadar import keys as key_space
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.security import envelope
from visswarm_fly.security.envelope import Sealer
from visswarm_fly.security.keydir import GROUND, KeyDir, agent_id_of, agent_name, load_private_key
from visswarm_fly.security.keyring import Keyring, load_keyring, read_revocation_list
from visswarm_fly.security.replay import ReplayWindow
from visswarm_fly.security.zenoh_config import secure_settings


def signer_for(key: str, swarm: str) -> str:
    """The node that must have signed a message put on `key`; MessageError `invalid` if
    the key is none of the swarm's (contracts.md key space)."""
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
        """The payload put on `key`, or MessageError with the reason to count (`now`: unix s)."""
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
    """Load node `node`'s keys from `keys_dir`; InputError (one line, exit 2) for a missing
    or readable key, a certificate the CA did not issue, or a revoked or unknown node."""
    try:
        agent_id_of(node)
    except ValueError as error:
        raise InputError(f"{keys_dir}: {error}") from None
    keydir = KeyDir(Path(keys_dir))
    keyring = load_keyring(keydir, now or dt.datetime.now(dt.UTC))
    if node not in keyring.keys:
        raise InputError(f"{keydir.cert(node)}: no certificate for {node}")
    if node in keyring.revoked:
        raise InputError(f"{keydir.cert(node)}: {node} is revoked")
    private_key = load_private_key(keydir.key(node))
    if private_key.public_key() != keyring.keys[node]:
        raise InputError(f"{keydir.key(node)}: not the key of {keydir.cert(node)}")
    guard = Guard(keyring, key_space.check_swarm(swarm), window or ReplayWindow())
    return SecureNode(node, keydir, swarm, Sealer(node, private_key), guard)
