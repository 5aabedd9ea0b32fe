"""How a payload travels on Zenoh: the codec protocol, and plain payloads (`--insecure`).

One place seals on publish and opens on receive, for every kind of message (pose,
status, command, mission): the `FadarExchange`, `CommandChannel` and `StatusPublisher`
of an agent and the ground station's `GroundLink` are each handed the node's codec.

- `SignedCodec(node)` (security/signed_codec.py): `seal` puts the payload in the node's
  envelope (its key, its boot id, the next sequence number, the stamp, bound to the Zenoh
  key it is put on);
  `open` checks it with the node's guard (the signer the key demands, the keyring, the
  replay window) and raises `MessageError` with the envelope's reason (`bad_signature`,
  `unknown_signer`, `wrong_signer`, `revoked`, `replayed`, `stale`, `undecodable`), or
  `reflected` (below).
- `PLAIN` (`PlainCodec`): the payload as it is. Anyone who reaches the network can send
  anything: for tests and the bench, only with an explicit `--insecure`.

Two things only the receiving process knows, checked by `SignedCodec.open` too:
- `reflected`: an envelope of this very process (our signer AND our boot id) put back to
  us: it never entered our replay window, so it would otherwise be taken as another
  process flying with our id (`duplicate_id`, a hold). One signed with our key in
  another boot IS another process with our key: left to the receivers as before.
- `note_start(wall)`: the node's receivers start now (`CommandChannel.start`,
  `FadarExchange.start`; else the first `seal`, a node's first message being after its
  start): a message stamped before is `replayed` (security/replay.py). `wall` is the
  receiver's own clock (unix s; virtual in a rehearsal), never the host's behind its back.

`open` also returns the message's `origin`: the signer and boot id in secure mode, b""
in plain mode. Receivers scope a payload's own sequence numbers (`out_of_order`) per
origin, so a restarted sender (a new boot) is accepted again at once, and a sequence
number can only be raised by a boot of the node that signed it; the envelope's replay
window already refuses every duplicate and every message outside the stamp window.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

INSECURE_WARNING = (
    "WARNING: --insecure: no TLS, no access control, no signatures: anyone who reaches"
    " this network can command the swarm"
)


@dataclass(frozen=True)
class Opened:
    """A received payload and who sent it in which boot (b"": unknown, plain mode)."""

    payload: bytes
    origin: bytes = b""


class Codec(Protocol):
    secure: bool
    own_origin: bytes  # the origin of what this node seals (b"": plain, unknown)

    def seal(self, payload: bytes, stamp: float, key: str) -> bytes:
        """The bytes to put on `key` for `payload` (`stamp`: its unix time, s)."""
        ...

    def open(self, key: str, data: bytes, wall: float) -> Opened:
        """The payload received on `key`, or MessageError (`wall`: unix s now)."""
        ...

    def note_start(self, wall: float) -> None:
        """This node's receivers start at `wall` (unix s): the first call counts."""
        ...


class PlainCodec:
    """Payloads as they are: no signature, no origin (`--insecure`)."""

    secure = False
    own_origin = b""
    _last = Opened(b"")  # the last payload opened: every receiver in one process (a rehearsal)

    def seal(self, payload: bytes, stamp: float, key: str) -> bytes:
        return payload

    def open(self, key: str, data: bytes, wall: float) -> Opened:
        last = self._last
        if last.payload is data:  # the same bytes: the same (immutable) Opened
            return last
        self._last = opened = Opened(data)
        return opened

    def note_start(self, wall: float) -> None:
        """Nothing to note: plain mode has no replay window."""


PLAIN = PlainCodec()
