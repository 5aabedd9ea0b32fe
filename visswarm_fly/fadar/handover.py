"""From Zenoh's callback threads to the asyncio loop, bounded: the intake's shell.

Zenoh calls a subscriber's callback on its own thread. `Intake.on_sample` (that
callback) applies `fadar.intake`'s decisions to each sample there, before anything is
copied, verified or decoded: the size cap on the sample's length, then the token buckets
per key and per claimed signer; what they refuse is counted, never queued. What they let
in goes to a `BatchedHandover`: a bounded queue (a full one refuses the newest,
`queue_full`) drained on the loop, at most `per_drain` items a loop iteration (the rest
wait for the next iteration, behind whatever else is due: the 30 Hz control tick waits
for one such batch at most), with one loop wake-up per batch from the threads. Nothing
here blocks, sleeps or awaits on a Zenoh thread.

Every refusal is counted by reason (`fadar.intake.REASONS`) on the thread, under a
lock, and handed to the loop within `FLUSH_PERIOD` s (`on_dropped(counts)`, on the loop:
the receiver adds them to the same `dropped` counters its decoders count in): the
loop-side counters are only ever written on the loop, so a status that reads them never
sees them change under it.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections import Counter, deque
from collections.abc import Callable, Mapping
from typing import TypeVarTuple

from visswarm_fly.fadar.intake import QUEUE_FULL, IntakeGate, size_refusal
from visswarm_fly.fadar.session_port import Payload, ReceivedSample

PER_DRAIN = 16  # items handled per loop iteration (each: a verification and a decode)
FLUSH_PERIOD = 0.2  # s: the longest a refusal waits before its count reaches the loop
DropSink = Callable[[Mapping[str, int]], None]
Ts = TypeVarTuple("Ts")


def hand_over(
    loop: asyncio.AbstractEventLoop, handler: Callable[[*Ts], object], *args: *Ts
) -> None:
    """Schedule `handler(*args)` on `loop` from a Zenoh thread (dropped if the loop is gone)."""
    with contextlib.suppress(RuntimeError):  # loop closed while Zenoh was still delivering
        loop.call_soon_threadsafe(handler, *args)


class BatchedHandover:
    """Calls `handler(*args)` on `loop`, in arrival order, for every `put` from any thread,
    waking the loop once per batch: a put while a drain is already scheduled only queues.
    (Each `call_soon_threadsafe` is a pipe write on the sender's thread and a read plus a
    loop iteration on the loop's; poses from 24 peers are 240 a second.) At most
    `capacity` items wait (a put beyond is refused and counted `queue_full`); a drain
    handles at most `per_drain` and schedules the rest for the next loop iteration. A
    handler that raises is reported to the loop's exception handler, like a `call_soon`
    callback, and the rest of the batch still runs. `count(reason)` counts a refusal made
    on a thread; `on_dropped` receives the counts on the loop."""

    def __init__(
        self,
        loop: asyncio.AbstractEventLoop,
        handler: Callable[..., object],
        capacity: int = 1024,
        per_drain: int = PER_DRAIN,
        on_dropped: DropSink | None = None,
    ) -> None:
        self.loop = loop
        self.handler = handler
        self.capacity = capacity
        self.per_drain = per_drain
        self.on_dropped = on_dropped
        self._items: deque[tuple[object, ...]] = deque()  # append/popleft are thread-safe
        self._scheduled = False
        self._counts: Counter[str] = Counter()  # refusals not yet handed to the loop
        self._lock = threading.Lock()
        self._flush_pending = False

    def put(self, *args: object) -> bool:
        """Queue one item (any thread); False when the queue was full (counted)."""
        if len(self._items) >= self.capacity:
            self.count(QUEUE_FULL)
            return False
        self._items.append(args)
        if not self._scheduled:
            self._scheduled = True
            hand_over(self.loop, self._drain)
        return True

    def count(self, reason: str) -> None:
        """One refusal (any thread), handed to `on_dropped` on the loop within FLUSH_PERIOD."""
        with self._lock:
            self._counts[reason] += 1
            if self._flush_pending:
                return
            self._flush_pending = True
        hand_over(self.loop, self.loop.call_later, FLUSH_PERIOD, self._flush)

    def _flush(self) -> None:
        with self._lock:
            counts, self._counts = self._counts, Counter()
            self._flush_pending = False
        if counts and self.on_dropped is not None:
            self.on_dropped(counts)

    def _drain(self) -> None:
        # Cleared before the queue is read: an item put after this schedules a new drain
        # (which may find the queue empty), so no item waits for a later put.
        self._scheduled = False
        items = self._items
        for _ in range(self.per_drain):
            if not items:
                return
            args = items.popleft()
            try:
                self.handler(*args)
            except Exception as error:
                self.loop.call_exception_handler(
                    {"message": "exception in a handed-over callback", "exception": error}
                )
        if items and not self._scheduled:  # the rest after whatever else is due
            self._scheduled = True
            self.loop.call_soon(self._drain)


def _length(payload: Payload) -> int | None:
    """The payload's length without copying it (None: it cannot tell, e.g. a test double)."""
    try:
        return len(payload)
    except TypeError:
        return None


class Intake:
    """One subscriber's way in: `on_sample` is its Zenoh callback. Admitted samples go
    to `handover` as (key, payload bytes, receive time on `clock`, monotonic s);
    `deletes=False` ignores DELETE samples (commands), else they pass as empty payloads."""

    def __init__(
        self,
        gate: IntakeGate,
        handover: BatchedHandover,
        clock: Callable[[], float],
        deletes: bool = True,
    ) -> None:
        self.gate = gate
        self.handover = handover
        self.clock = clock
        self.deletes = deletes

    def on_sample(self, sample: ReceivedSample) -> None:
        import zenoh

        if not self.deletes and sample.kind == zenoh.SampleKind.DELETE:
            return
        key = str(sample.key_expr)
        payload = sample.payload
        size = _length(payload)
        reason = size_refusal(key, size) if size is not None else None
        if reason is None:
            data = payload.to_bytes()
            now = self.clock()
            reason = size_refusal(key, len(data)) if size is None else None
            reason = reason or self.gate.rate_refusal(key, data, now)
            if reason is None:
                self.handover.put(key, data, now)
                return
        self.handover.count(reason)
