"""The revocation list in flight: the ground station hands it out, every node takes it.

`keys revoke DIR --ids K` writes the CA-signed `revoked.crl` into the key directory.
A running swarm learns of it like this (secure mode only; `--insecure` has no keys):

- Ground (`RevocationHandout`, in `mission run`): once a second it looks at the key
  directory's `revoked.crl` (a `stat`: read again only when its mtime, size or inode
  changed), checks a changed list against its own CA and applies it to its own guard
  (from then on the station drops the revoked nodes' poses and statuses: its record stops
  taking them), and puts the list it holds on `visswarm/<swarm>/crl` every second, so a
  node that joins late or missed a put has it within about a second.
- Agents (`RevocationFeed`): subscribe the key (from start, before the mission) and hand
  every list to the node's guard, which takes it only if the swarm CA signed it and its
  CRL number is higher than the one held (never a roll-back: the union of revocations is
  kept). From then on the revoked node's poses, statuses and commands are dropped by the
  envelope check and counted `revoked`. A list the guard refuses is counted here by
  reason (`crl.bad_signature`: not the CA's, e.g. made with a stolen ground key;
  `crl.rolled_back`: an older number; `crl.undecodable`, `crl.invalid`). An agent whose
  OWN certificate is on the list sets `own_revoked` (its lifecycle lands it).

The list goes out as the CA signed it (DER), not in a signed envelope: the CA's signature
is the whole authority of a revocation and the CRL number is its replay and roll-back
protection, so an envelope would add nothing a receiver could rely on; and a node never
needs the ground key to learn of a revocation, even of the ground key itself (a stolen
ground key may put on this key, the access control allows it, but can only repeat lists
the CA made). The access control lets only `ground` put it (zenoh_config.py).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections import Counter
from collections.abc import Callable
from typing import Any

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import Codec, SignedCodec
from visswarm_fly.fadar.exchange import hand_over, sample_parts
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security.node import SecureNode

HAND_OUT_PERIOD = 1.0  # s between puts of the list (and looks at the file)
Say = Callable[[str], None]


def _der(data: bytes) -> bytes:
    """The DER bytes of a PEM or DER CRL (unchanged if it is not PEM)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    if not data.lstrip().startswith(b"-----BEGIN"):
        return data
    return x509.load_pem_x509_crl(data).public_bytes(serialization.Encoding.DER)


class RevocationHandout:
    """The ground station's side: watch `revoked.crl`, apply it, put it at 1 Hz."""

    def __init__(self, session: Any, swarm: str, node: SecureNode, say: Say) -> None:
        self.session = session
        self.key = keys.crl_key(swarm)
        self.node = node
        self.say = say
        self.current: bytes | None = None  # DER of the list held and handed out
        self.number = -1  # its CRL number
        self.puts = 0
        self._seen: tuple[int, int, int] | None = None  # (mtime_ns, size, inode) last read

    @classmethod
    def of(cls, session: Any, swarm: str, codec: Codec, say: Say) -> RevocationHandout | None:
        """The hand-out of a secure node's codec; None in plain mode (no keys)."""
        if not isinstance(codec, SignedCodec):
            return None
        return cls(session, swarm, codec.node, say)

    def poll(self) -> None:
        """Look at the file; take a changed list (bad ones are said once per change)."""
        path = self.node.keydir.revocation_list
        try:
            info = path.stat()
            seen = (info.st_mtime_ns, info.st_size, info.st_ino)
            if seen == self._seen:
                return
            self._seen = seen
            data = path.read_bytes()
        except OSError:
            return  # no list (yet): nothing revoked
        try:
            newly = self.node.guard.apply_revocation_list(data)
            der = _der(data)
        except (MessageError, ValueError) as error:  # the list held stays handed out
            self.say(f"{path}: not handed out: {error}")
            return
        number = self.node.guard.revocation_number
        if number != self.number:
            revoked = ", ".join(sorted(self.node.guard.keyring.revoked)) or "nobody"
            self.say(f"revocation list {number} ({path}): revoked {revoked};"
                     f" handed out on {self.key} every {HAND_OUT_PERIOD:g} s")  # fmt: skip
        self.current, self.number = der, number
        if self.node.name in newly:
            self.say(f"this ground station's own key ({self.node.name}) is revoked:"
                     " the agents will refuse its commands")  # fmt: skip

    def put(self) -> None:
        """Put the list held (if any) on the crl key: congestion control DROP and below
        the commands' priority (a slow link drops a copy, the next comes within a second;
        the station's loop never waits for it and a land command is never behind it)."""
        import zenoh

        if self.current is None:
            return
        self.session.put(
            self.key,
            self.current,
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.DATA_HIGH,
        )
        self.puts += 1

    async def run(self, period: float = HAND_OUT_PERIOD) -> None:
        """Poll and put every `period` s until cancelled (an error is said, never raised)."""
        while True:
            try:
                self.poll()
                self.put()
            except Exception as error:  # a network hiccup must not end the hand-out
                self.say(f"revocation list hand-out: {error!r}"[:200])
            await asyncio.sleep(period)


class RevocationFeed:
    """An agent's side: every list put on the crl key goes to the node's guard."""

    def __init__(
        self, session: Any, swarm: str, loop: asyncio.AbstractEventLoop, node: SecureNode
    ) -> None:
        self.session = session
        self.key = keys.crl_key(swarm)
        self.loop = loop
        self.node = node
        self.dropped: Counter[str] = Counter()
        self.taken: list[tuple[int, frozenset[str]]] = []  # (CRL number, newly revoked)
        self.own_revoked = ""  # why this node's own key is revoked ("" = it is not)
        self.listeners: list[Callable[[int, frozenset[str]], None]] = []
        self._last: bytes = b""  # the bytes of the last list received (re-puts are cheap)
        self._declared: Any = None

    @classmethod
    def of(
        cls, session: Any, swarm: str, loop: asyncio.AbstractEventLoop, codec: Codec
    ) -> RevocationFeed | None:
        """The feed of a secure node's codec; None in plain mode (no keys)."""
        if not isinstance(codec, SignedCodec):
            return None
        return cls(session, swarm, loop, codec.node)

    def start(self) -> None:
        loop = self.loop

        def on_list(sample: Any) -> None:
            _, payload, gone = sample_parts(sample)
            if not gone:
                hand_over(loop, self.offer, payload)

        self._declared = self.session.declare_subscriber(self.key, on_list)

    def close(self) -> None:
        if self._declared is not None:
            with contextlib.suppress(Exception):
                self._declared.undeclare()
            self._declared = None

    def offer(self, data: bytes) -> frozenset[str]:
        """One received list (on the loop): the nodes it newly revokes; refusals counted."""
        if data == self._last:
            return frozenset()  # the same list again (1 Hz): checked already
        try:
            newly = self.node.guard.apply_revocation_list(data)
        except MessageError as error:
            self.dropped[error.reason] += 1
            return frozenset()
        self._last = data
        number = self.node.guard.revocation_number
        if newly:
            self.taken.append((number, newly))
            if self.node.name in newly:
                self.own_revoked = (
                    f"this agent's key ({self.node.name}) is revoked (revocation list {number})"
                )
            for listener in self.listeners:
                listener(number, newly)
        return newly

