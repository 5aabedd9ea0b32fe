"""The signed envelope around every payload: who sent it, in which boot, and its signature.

Wire layout (big-endian), 95 bytes + signer name + payload:

    magic     4   b"VSE1"
    n         1   length of the signer name (1..32)
    signer    n   ASCII node name: `ground` or `agent-<id>`
    boot_id   8   random per process start (`new_boot_id`)
    seq       8   unsigned, from 0 within the boot
    stamp     8   IEEE double, unix s
    payload   *   the message (messages.encode_*: JSON)
    signature 64  Ed25519 over DOMAIN + len(topic) (2 bytes) + topic + everything above

`topic` (the Zenoh key the message is put on) is signed but not sent: the receiver
passes the key it received on, so a message cannot be moved to another key. Pass ""
on both sides to leave it out.

`open` checks, in this order, and raises `MessageError(reason, detail)` with the first
failing reason: `undecodable` (not an envelope), `wrong_signer` (not the node the key
expects), `unknown_signer`, `revoked`, `expired` (the signer's certificate is not valid
at `now`), `bad_signature`, then the replay window's `stale`
and `replayed` (also for a message stamped before the receiver started). It is pure:
time is passed in, the window is the caller's state. `origin` names the sender's boot;
the codec (fadar/codec.py) drops an envelope of its own origin as `reflected`.
"""

from __future__ import annotations

import math
import os
import struct

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from visswarm_fly.fadar.envelope_shape import (
    MAGIC,
    MAX_ENVELOPE_BYTES,
    MAX_SIGNER,
    SIGNATURE_BYTES,
    TAIL_BYTES,
)
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security.keyring import Keyring
from visswarm_fly.security.replay import MAX_SEQ, ReplayWindow

DOMAIN = b"visswarm-fly signed envelope v1\x00"  # never a prefix of a TLS signed message
_TAIL = struct.Struct(">8sQd")  # boot_id, seq, stamp
assert _TAIL.size == TAIL_BYTES

REASONS = (
    "bad_signature",  # the signature does not verify: tampered, or not the signer's key
    "unknown_signer",  # a signer name the keyring has no certificate for
    "wrong_signer",  # a valid-looking signer, but not the one this key expects
    "revoked",  # the signer's certificate is on the revocation list
    "expired",  # the signer's certificate is not valid now (its validity period)
    "replayed",  # this (signer, boot, sequence) was accepted already, or stamped before
    # the receiver started (replay.py)
    "stale",  # stamped outside the window around now
)


def new_boot_id() -> bytes:
    """A fresh random boot id: call once per process start."""
    return os.urandom(8)


def _signed_bytes(topic: str, body: bytes | memoryview) -> bytes:
    encoded = topic.encode("utf-8")
    return b"".join((DOMAIN, struct.pack(">H", len(encoded)), encoded, body))


def seal(
    payload: bytes,
    signer: str,
    private_key: Ed25519PrivateKey,
    boot_id: bytes,
    seq: int,
    stamp: float,
    topic: str = "",
) -> bytes:
    """The envelope of `payload` signed by `signer` (ValueError for arguments out of range)."""
    name = signer.encode("ascii")
    if not 1 <= len(name) <= MAX_SIGNER or len(boot_id) != 8:
        raise ValueError("seal: signer of 1..32 ASCII characters and an 8-byte boot id")
    if not 0 <= seq <= MAX_SEQ or not math.isfinite(stamp):
        raise ValueError("seal: sequence 0..2^64-1 and a finite stamp")
    body = b"".join((MAGIC, bytes((len(name),)), name, _TAIL.pack(boot_id, seq, stamp), payload))
    return body + private_key.sign(_signed_bytes(topic, body))


class Sealer:
    """One sender's signing state: its name, key, boot id (fresh per instance) and the next
    sequence number, shared by everything it puts (pose, status, commands, missions)."""

    def __init__(self, signer: str, private_key: Ed25519PrivateKey, boot_id: bytes | None = None):
        self.signer = signer
        self.private_key = private_key
        self.boot_id = boot_id if boot_id is not None else new_boot_id()
        self.seq = 0

    def seal(self, payload: bytes, stamp: float, topic: str = "") -> bytes:
        """`payload` sealed with the next sequence number; `stamp` unix s."""
        data = seal(payload, self.signer, self.private_key, self.boot_id, self.seq, stamp, topic)
        self.seq += 1
        return data


def open(  # `envelope.open` reads as what it is (shadows the builtin in this module only)
    data: bytes,
    keyring: Keyring,
    expected_signer: str,
    now: float,
    window: ReplayWindow,
    topic: str = "",
) -> bytes:
    """The payload of an envelope from `expected_signer`, recorded in `window`; or
    MessageError with one of `REASONS` (or `undecodable`). `now`: unix s."""
    if not len(MAGIC) + 1 + _TAIL.size + SIGNATURE_BYTES < len(data) <= MAX_ENVELOPE_BYTES:
        raise MessageError("undecodable", f"{len(data)} bytes is no envelope")
    if data[:4] != MAGIC:
        raise MessageError("undecodable", "not a signed envelope")
    n = data[4]
    head = 5 + n + _TAIL.size
    if not 1 <= n <= MAX_SIGNER or len(data) < head + SIGNATURE_BYTES:
        raise MessageError("undecodable", "bad envelope header")
    try:
        signer = data[5 : 5 + n].decode("ascii")
    except UnicodeDecodeError:
        raise MessageError("undecodable", "signer name is not ASCII") from None
    if signer != expected_signer:
        raise MessageError("wrong_signer", f"{signer[:32]!r}, expected {expected_signer}")
    key = keyring.signer_key(signer, now)
    body, signature = data[:-SIGNATURE_BYTES], data[-SIGNATURE_BYTES:]
    try:
        key.verify(signature, _signed_bytes(topic, body))
    except InvalidSignature:
        raise MessageError("bad_signature", f"from {signer}") from None
    boot_id, seq, stamp = _TAIL.unpack_from(data, 5 + n)
    if not math.isfinite(stamp):
        raise MessageError("stale", "stamp is not finite")
    window.admit(signer, boot_id, seq, stamp, now)
    return data[head:-SIGNATURE_BYTES]


def origin(data: bytes) -> bytes:
    """Who sent an envelope `open` accepted, in which boot: the signer name and boot id
    bytes (a key to scope a payload's own sequence numbers to one boot of one sender)."""
    n = data[4]
    return bytes(data[5 : 5 + n + 8])
