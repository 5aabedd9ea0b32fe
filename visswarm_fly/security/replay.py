"""Replay window: each authenticated (signer, boot, sequence) is accepted at most once.

Pure (the time `now`, unix s, is passed in). Fed only with messages whose signature has
been verified, so a signer's state can be moved by nobody but that signer.

- A sender's sequence numbers are scoped to its BOOT: a fresh random 64-bit boot id per
  process start, sequence from 0. Each (signer, boot) has its own window: the highest
  sequence seen and a bitmap of the `width` sequences below it, so reordering across
  Zenoh priorities within `width` is fine and every duplicate is `replayed`.
- The stamp window: a message stamped more than `max_age` s before `now` or more than
  `max_future` s after it is `stale`. That bounds how long a captured message is worth
  anything, whatever happens to the state.
- A restarted sender (an unknown boot id) is accepted at once, as long as its stamp is
  newer than the signer's `floor` (below).
- A restarted RECEIVER starts with an empty window, so it would take again whatever was
  captured up to `max_age` s before it started. After `note_start(now)` (the receiver's
  own start, on the clock its `now` comes from) a message stamped before it is `replayed`,
  whatever its signer and boot (a known boot too: its older messages, never seen by this
  window, would fit below its top). Nothing genuine is lost for long:
  senders re-send their state (poses 10 Hz, statuses and the ground's heartbeat 2 Hz, the
  mission hand-out 1 Hz while the station waits for its agents) and a command sent after
  the start is stamped after it (clocks in step, docs/flight.md). Without the call, no
  such floor.
- Sequence poisoning cannot outlive its boot: a message with sequence 2^53 (or 2^64-1)
  only moves the window of the boot it claims; the next boot starts a fresh window.
- Memory is bounded: at most `boots_per_signer` boots are kept per signer. A boot is
  forgotten when it has been quiet for longer than the stamp window (every message of it
  we saw is stale by then), or, when the table is full, the quietest boot is evicted and
  the signer's `floor` is raised to the newest stamp seen from it: a message from an
  unknown boot stamped at or before the floor may be a replay of the evicted boot and is
  refused as `replayed`. A genuine new boot stamps after the floor (time moves on), and
  the floor cannot exceed `now + max_future`, so it locks nobody out for long.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from visswarm_fly.fadar.messages import MessageError

MAX_SEQ = 2**64 - 1


@dataclass
class _Boot:
    top: int  # highest sequence seen
    seen: int  # bit i set: sequence top - i seen (bit 0 is top itself)
    newest_stamp: float  # s, the newest stamp seen from this boot
    last_heard: float  # s, `now` of the last accepted message


@dataclass
class _Signer:
    boots: dict[bytes, _Boot] = field(default_factory=dict)
    floor: float = float("-inf")


class ReplayWindow:
    """Accept-once bookkeeping for authenticated messages (see the module doc)."""

    def __init__(
        self,
        max_age: float = 10.0,
        max_future: float = 2.0,
        width: int = 1024,
        boots_per_signer: int = 4,
    ) -> None:
        if max_age <= 0 or max_future < 0 or width < 1 or boots_per_signer < 1:
            raise ValueError("ReplayWindow: max_age > 0, max_future >= 0, width, boots >= 1")
        self.max_age = max_age
        self.max_future = max_future
        self.width = width
        self.boots_per_signer = boots_per_signer
        self.started = float("-inf")  # unix s, the receiver's start (`note_start`)
        self._signers: dict[str, _Signer] = {}

    def note_start(self, now: float) -> None:
        """The receiver starts at `now` (unix s): from here on a message stamped before it
        is `replayed`. The first call counts (a node's receivers start one after another)."""
        if self.started == float("-inf"):
            self.started = now

    def admit(self, signer: str, boot_id: bytes, seq: int, stamp: float, now: float) -> None:
        """Record the message, or raise MessageError `stale` / `replayed` (state unchanged)."""
        if not 0 <= seq <= MAX_SEQ:
            raise MessageError("invalid", f"sequence {seq} outside [0, 2^64)")
        age = now - stamp
        if age > self.max_age:
            raise MessageError("stale", f"{age:.1f} s old")
        if -age > self.max_future:
            raise MessageError("stale", f"{-age:.1f} s in the future")
        if stamp < self.started:
            raise MessageError("replayed", f"stamped {self.started - stamp:.1f} s before our start")
        state = self._signers.setdefault(signer, _Signer())
        self._forget_quiet(state, now)
        boot = state.boots.get(boot_id)
        if boot is None:
            if stamp <= state.floor:
                raise MessageError("replayed", "unknown boot, stamped before a forgotten one")
            if len(state.boots) >= self.boots_per_signer:
                self._evict_quietest(state)
            state.boots[boot_id] = _Boot(seq, 1, stamp, now)
            return
        if seq > boot.top:
            shift = seq - boot.top
            boot.seen = ((boot.seen << shift) | 1) if shift < self.width else 1
            boot.seen &= (1 << self.width) - 1
            boot.top = seq
        else:
            offset = boot.top - seq
            if offset >= self.width:
                raise MessageError("replayed", f"sequence {seq} below the window ({boot.top})")
            if boot.seen >> offset & 1:
                raise MessageError("replayed", f"sequence {seq} seen already")
            boot.seen |= 1 << offset
        boot.newest_stamp = max(boot.newest_stamp, stamp)
        boot.last_heard = now

    def boots(self, signer: str) -> int:
        """How many boots of `signer` are remembered (for tests and status)."""
        state = self._signers.get(signer)
        return len(state.boots) if state else 0

    def _forget_quiet(self, state: _Signer, now: float) -> None:
        """Drop boots whose every seen message is stale now (a replay of them is `stale`)."""
        for boot_id, boot in list(state.boots.items()):
            if now - boot.newest_stamp > self.max_age:
                del state.boots[boot_id]

    def _evict_quietest(self, state: _Signer) -> None:
        boot_id = min(state.boots, key=lambda b: state.boots[b].last_heard)
        state.floor = max(state.floor, state.boots.pop(boot_id).newest_stamp)
