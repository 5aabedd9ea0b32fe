"""The revocation list in flight: the ground station hands it out, every node takes it.

`keys revoke DIR --ids K` writes the CA-signed `revoked.crl` into the key directory.
A running swarm learns of it like this (secure mode only; `--insecure` has no keys):

- Ground (`RevocationHandout`, in `mission run`): once a second it looks at the key
  directory's `revoked.crl` (a `stat`: read again only when its mtime, size or inode
  changed), checks a changed list against its own CA and applies it to its own guard
  (from then on the station drops the revoked nodes' poses and statuses: its record stops
  taking them), and puts the list it holds on `visswarm/<swarm>/crl` every second, so a
  node that joins late or missed a put has it within about a second. Every one-shot
  command (`mission status/target/release/land/abort/resume`, ground/one_shot.py) hands
  it out too (`at_start`): as it starts, and again once it hears the first agent.
- Agents (`RevocationFeed`): subscribe the key (from start, before the mission) and hand
  every list to the node's guard, which takes it only if the swarm CA signed it and its
  CRL number is higher than the one held (never a roll-back: the union of revocations is
  kept). From then on the revoked node's poses, statuses and commands are dropped by the
  envelope check and counted `revoked`. A list the guard refuses is counted here by
  reason (`crl.bad_signature`: not the CA's, e.g. made with a stolen ground key;
  `crl.rolled_back`: an older number; `crl.undecodable`, `crl.invalid`), and so are
  those the intake refuses unread (`crl.too_large`, `crl.rate_limited`: fadar/intake.py).
  An agent whose OWN certificate is on the list sets `own_revoked` (its lifecycle lands it).
- The agent keeps the newest list it took as its key directory's `revoked.crl`
  (`keep_revocation_list`: PEM, as `keys revoke` writes it; a temporary file in the same
  directory, then a rename; 0644; never written through a link; never over a newer list of
  the CA), which `load_node` reads at its next start: a restarted agent refuses the
  revoked nodes from its first second (its access control leaves them out too). `kept`
  says where it went, or why not (the list is applied all the same).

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
import errno
import os
import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import Codec
from visswarm_fly.fadar.handover import BatchedHandover, Intake
from visswarm_fly.fadar.intake import CRL_QUEUE, IntakeGate
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.fadar.session_port import Declared, Session
from visswarm_fly.security.keyring import MAX_CRL_BYTES, read_revocation_list
from visswarm_fly.security.node import SecureNode
from visswarm_fly.security.signed_codec import SignedCodec

HAND_OUT_PERIOD = 1.0  # s between puts of the list (and looks at the file)
Say = Callable[[str], None]


def _der(data: bytes) -> bytes:
    """The DER bytes of a PEM or DER CRL (unchanged if it is not PEM)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    if not data.lstrip().startswith(b"-----BEGIN"):
        return data
    return x509.load_pem_x509_crl(data).public_bytes(serialization.Encoding.DER)


def _pem(data: bytes) -> bytes:
    """The PEM text of a DER or PEM CRL (as `keys revoke` writes `revoked.crl`)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    if data.lstrip().startswith(b"-----BEGIN"):
        return data
    return x509.load_der_x509_crl(data).public_bytes(serialization.Encoding.PEM)


# ------------------------------------------------------------------ the agent's kept copy


def keep_decision(received: int, on_file: int | None) -> bool:
    """Whether a list numbered `received` replaces the file's: only over no list (-1) or an
    older one; never over a newer or equal one, nor over a file that holds no list of the
    CA (None: a link, another file, or one being written: left alone, and said)."""
    return on_file is not None and received > on_file


def _number_on_file(path: Path, node: SecureNode) -> tuple[int | None, str]:
    """The CRL number of the list at `path` (-1: no file), or None and why it is left alone.
    Opened without following a link."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except FileNotFoundError:
        return -1, ""
    except OSError as error:
        if error.errno == errno.ELOOP:
            return None, "a symbolic link (left alone)"
        return None, error.strerror or str(error)
    with os.fdopen(fd, "rb") as handle:
        data = handle.read(MAX_CRL_BYTES + 1)
    try:
        return read_revocation_list(data, node.guard.keyring.ca).number, ""
    except MessageError as error:
        return None, f"holds no list of this CA ({error.detail}; left alone)"


def _replace(path: Path, data: bytes) -> None:
    """Write `path` whole or not at all: a temporary file in the same directory (created
    exclusively, never through a link), 0644, synced, then renamed over `path`."""
    fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            os.fchmod(handle.fileno(), 0o644)  # owner-only writable, whatever the umask
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)  # a link at `path` is replaced, never followed
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    with contextlib.suppress(OSError):  # the rename itself made durable
        directory = os.open(path.parent, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)


def keep_revocation_list(node: SecureNode, crl: bytes) -> str:
    """Keep `crl` (a list the node's guard took: DER or PEM) as its key directory's
    `revoked.crl` unless the file holds that list or a newer one; what was done, in words
    (never raises: a list not kept is still applied)."""
    path = node.keydir.revocation_list
    try:
        received = read_revocation_list(crl, node.guard.keyring.ca).number
        on_file, why = _number_on_file(path, node)
        if not keep_decision(received, on_file):
            return f"not kept: {path}: {why}" if on_file is None else f"{path} holds list {on_file}"
        _replace(path, _pem(crl))
    except (OSError, ValueError) as error:  # MessageError is a ValueError
        return f"not kept: {path}: {getattr(error, 'strerror', None) or error}"
    return f"kept in {path}"


class RevocationHandout:
    """The ground station's side: watch `revoked.crl`, apply it, put it at 1 Hz."""

    def __init__(
        self, session: Session, swarm: str, node: SecureNode, say: Say,
        every: float | None = HAND_OUT_PERIOD,
    ) -> None:
        self.session = session
        self.key = keys.crl_key(swarm)
        self.node = node
        self.say = say
        self.every = every  # s between puts, as said in the log (None: a one-shot's)
        self.current: bytes | None = None  # DER of the list held and handed out
        self.number = -1  # its CRL number
        self.puts = 0
        self._seen: tuple[int, int, int] | None = None  # (mtime_ns, size, inode) last read

    @classmethod
    def of(
        cls, session: Session, swarm: str, codec: Codec, say: Say,
        every: float | None = HAND_OUT_PERIOD,
    ) -> RevocationHandout | None:
        """The hand-out of a secure node's codec; None in plain mode (no keys)."""
        if not isinstance(codec, SignedCodec):
            return None
        return cls(session, swarm, codec.node, say, every)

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
            how = f"every {self.every:g} s" if self.every is not None else "by this command"
            self.say(f"revocation list {number} ({path}): revoked {revoked};"
                     f" handed out on {self.key} {how}")
        self.current, self.number = der, number
        if self.node.name in newly:
            self.say(f"this ground station's own key ({self.node.name}) is revoked:"
                     " the agents will refuse its commands")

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

    async def at_start(
        self, heard: Callable[[], bool], within: float, monotonic: Callable[[], float]
    ) -> None:
        """A one-shot command's hand-out: the list put as the command starts, and once more
        as soon as `heard()` (an agent's status arrived: the links are up; a put before
        they are reaches nobody), if within `within` s of `monotonic` (an error is said,
        never raised)."""
        try:
            self.poll()
            self.put()
            deadline = monotonic() + within
            while not heard() and monotonic() < deadline:
                await asyncio.sleep(0.05)
            if heard():
                self.put()
        except Exception as error:  # a network hiccup must not end the command
            self.say(f"revocation list hand-out: {error!r}"[:200])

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
        self, session: Session, swarm: str, loop: asyncio.AbstractEventLoop, node: SecureNode
    ) -> None:
        self.session = session
        self.key = keys.crl_key(swarm)
        self.loop = loop
        self.node = node
        self.dropped: Counter[str] = Counter()
        self.taken: list[tuple[int, frozenset[str]]] = []  # (CRL number, newly revoked)
        self.own_revoked = ""  # why this node's own key is revoked ("" = it is not)
        self.listeners: list[Callable[[int, frozenset[str]], None]] = []
        self.kept = ""  # where the newest list taken was kept, or why not (in words)
        self._last: bytes = b""  # the bytes of the last list received (re-puts are cheap)
        self._declared: Declared | None = None

    @classmethod
    def of(
        cls, session: Session, swarm: str, loop: asyncio.AbstractEventLoop, codec: Codec
    ) -> RevocationFeed | None:
        """The feed of a secure node's codec; None in plain mode (no keys)."""
        if not isinstance(codec, SignedCodec):
            return None
        return cls(session, swarm, loop, codec.node)

    def start(self) -> None:
        # The intake's size cap and token bucket (fadar/intake.py: a list is no envelope,
        # so per key only) and a bounded queue: a flood on the key costs the loop nothing.
        lists = BatchedHandover(self.loop, self._offered, CRL_QUEUE, on_dropped=self.dropped.update)
        on_list = Intake(IntakeGate(secure=False), lists, self.loop.time, deletes=False).on_sample
        self._declared = self.session.declare_subscriber(self.key, on_list)

    def close(self) -> None:
        if self._declared is not None:
            with contextlib.suppress(Exception):
                self._declared.undeclare()
            self._declared = None

    def _offered(self, key: str, data: bytes, received: float) -> None:
        self.offer(data)

    def offer(self, data: bytes) -> frozenset[str]:
        """One received list (on the loop): the nodes it newly revokes; refusals counted."""
        if data == self._last:
            return frozenset()  # the same list again (1 Hz): checked already
        held = self.node.guard.revocation_number
        try:
            newly = self.node.guard.apply_revocation_list(data)
        except MessageError as error:
            self.dropped[error.reason] += 1
            return frozenset()
        self._last = data
        number = self.node.guard.revocation_number
        if number > held:  # a newer list: kept for the next start (before it is told)
            self.kept = keep_revocation_list(self.node, data)
        if newly:
            self.taken.append((number, newly))
            if self.node.name in newly:
                self.own_revoked = (
                    f"this agent's key ({self.node.name}) is revoked (revocation list {number})"
                )
            for listener in self.listeners:
                listener(number, newly)
        return newly
