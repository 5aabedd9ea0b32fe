"""Application-level link faults for tests: a TCP relay (Zenoh links) and a UDP relay (MAVLink).

This machine has no tc/netem, so a test puts a relay between two parts and impairs what
passes through it. Both relays run on one asyncio loop in a daemon thread, bind loopback
only, hold at most `MAX_QUEUED` chunks per direction (the reader waits when it is full, so
memory stays bounded), and close everything in `close()` (also as a context manager).
Every control method is thread-safe and returns at once.

TcpRelay(routes={listen_port: upstream_port, ...}): one relay, several listening ports,
one impairment shared by every connection it carries:

    relay.cut(3.0)        # abort every connection now and refuse new ones for 3 s
    relay.cut()           # ... until relay.restore()
    relay.impair(delay=0.3, jitter=0.05, loss=0.1, stall=0.2)
    relay.impair()        # back to a clean link
    relay.stats           # RelayStats: connections, refused, bytes forwarded, chunks stalled

Delay and jitter are applied per chunk read (s); TCP keeps order, so a chunk never leaves
before the one read before it (jitter cannot reorder). `loss` is the probability that a
chunk is "lost": over TCP a loss shows as a stall while the sender retransmits, so that
chunk (and everything behind it) waits `stall` s more.

UdpRelay(listen_port, forward_port): datagrams arriving on `listen_port` from anyone but
the forward side go to 127.0.0.1:forward_port; datagrams from the forward side go back to
the last other sender. `drop(2.0)` discards everything in both directions for 2 s.
"""

from __future__ import annotations

import asyncio
import contextlib
import random
import threading
import time
from collections.abc import Callable, Coroutine, Mapping
from dataclasses import dataclass
from typing import TypeVar

HOST = "127.0.0.1"
MAX_QUEUED = 256  # chunks per direction of one connection
CHUNK = 65536
T = TypeVar("T")


@dataclass
class RelayStats:
    connections: int = 0  # accepted and connected upstream
    refused: int = 0  # accepted while cut (closed at once) or upstream refused
    cuts: int = 0
    forwarded: int = 0  # bytes (TCP) or datagrams (UDP) delivered
    dropped: int = 0  # datagrams discarded while dropping (UDP)
    stalled: int = 0  # chunks given a loss stall (TCP)


@dataclass(frozen=True)
class Impairment:
    """Added per chunk: `delay` ± uniform `jitter` s; with probability `loss` a `stall` s more."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    stall: float = 0.2


class _LoopThread:
    """An asyncio loop of its own in a daemon thread."""

    def __init__(self, name: str) -> None:
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, name=name, daemon=True)
        self._thread.start()

    def run(self, coro: Coroutine[object, None, T], timeout: float = 10.0) -> T:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def call(self, fn: Callable[[], None]) -> None:
        self.loop.call_soon_threadsafe(fn)

    def stop(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._thread.join(5.0)
        if not self.loop.is_running():
            self.loop.close()


class TcpRelay:
    """Relays TCP from each `listen` port to its upstream port on loopback, impairably."""

    def __init__(self, routes: Mapping[int, int], seed: int = 0) -> None:
        self.routes = dict(routes)
        self.stats = RelayStats()
        self._impairment = Impairment()
        self._rng = random.Random(seed)
        self._cut = False
        self._restore_handle: asyncio.TimerHandle | None = None
        self._writers: set[asyncio.StreamWriter] = set()
        self._tasks: set[asyncio.Task[None]] = set()
        self._servers: list[asyncio.Server] = []
        self._thread = _LoopThread("tcp-relay")
        try:
            self._thread.run(self._start())
        except BaseException:
            self._thread.stop()
            raise

    # ------------------------------------------------------------------ control

    def cut(self, seconds: float | None = None) -> None:
        """Abort every connection and refuse new ones, for `seconds` (None: until restore())."""
        self._thread.call(lambda: self._do_cut(seconds))

    def restore(self) -> None:
        self._thread.call(self._do_restore)

    @property
    def is_cut(self) -> bool:
        return self._cut

    def impair(self, delay: float = 0.0, jitter: float = 0.0, loss: float = 0.0,
               stall: float = 0.2) -> None:
        """Set the impairment of every chunk read from now on (all zero: a clean link)."""
        if delay < 0 or jitter < 0 or not 0.0 <= loss <= 1.0 or stall < 0:
            raise ValueError("delay, jitter, stall >= 0 and 0 <= loss <= 1")
        self._impairment = Impairment(delay, jitter, loss, stall)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._thread.run(self._stop(), timeout=5.0)
        self._thread.stop()

    def __enter__(self) -> TcpRelay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ loop side

    async def _start(self) -> None:
        for listen, upstream in self.routes.items():
            server = await asyncio.start_server(self._acceptor(upstream), HOST, listen)
            self._servers.append(server)

    async def _stop(self) -> None:
        for server in self._servers:
            server.close()
        self._abort_all()
        for task in list(self._tasks):
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        for server in self._servers:
            with contextlib.suppress(Exception):
                async with asyncio.timeout(2.0):
                    await server.wait_closed()

    def _do_cut(self, seconds: float | None) -> None:
        self._cut = True
        self.stats.cuts += 1
        self._abort_all()
        if self._restore_handle is not None:
            self._restore_handle.cancel()
            self._restore_handle = None
        if seconds is not None:
            self._restore_handle = asyncio.get_running_loop().call_later(seconds, self._do_restore)

    def _do_restore(self) -> None:
        self._cut = False
        if self._restore_handle is not None:
            self._restore_handle.cancel()
            self._restore_handle = None

    def _abort_all(self) -> None:
        for writer in list(self._writers):
            writer.transport.abort()
        self._writers.clear()

    def _spawn(self, coro: Coroutine[object, None, None]) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _acceptor(self, upstream: int) -> Callable[
            [asyncio.StreamReader, asyncio.StreamWriter], Coroutine[object, None, None]]:
        async def accept(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            await self._accept(reader, writer, upstream)

        return accept

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter,
                      upstream: int) -> None:
        if self._cut:
            self.stats.refused += 1
            writer.transport.abort()
            return
        try:
            up_reader, up_writer = await asyncio.open_connection(HOST, upstream)
        except OSError:
            self.stats.refused += 1
            writer.transport.abort()
            return
        if self._cut:  # cut while we were connecting
            self.stats.refused += 1
            writer.transport.abort()
            up_writer.transport.abort()
            return
        self.stats.connections += 1
        self._writers.update((writer, up_writer))
        self._spawn(self._pipe(reader, up_writer, writer))
        self._spawn(self._pipe(up_reader, writer, up_writer))

    async def _pipe(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter,
                    other: asyncio.StreamWriter) -> None:
        """Copy reader -> writer with the impairment; a bounded queue between the two."""
        queue: asyncio.Queue[tuple[float, bytes] | None] = asyncio.Queue(MAX_QUEUED)
        sender = asyncio.get_running_loop().create_task(self._send(queue, writer))
        release = 0.0
        try:
            while True:
                data = await reader.read(CHUNK)
                if not data:
                    break
                release = max(release, time.monotonic() + self._extra())
                await queue.put((release, data))
            await queue.put(None)
            await sender
        except (OSError, asyncio.IncompleteReadError):
            pass
        finally:
            sender.cancel()
            await asyncio.gather(sender, return_exceptions=True)
            for w in (writer, other):
                w.transport.abort()
                self._writers.discard(w)

    def _extra(self) -> float:
        imp = self._impairment
        extra = imp.delay + (self._rng.uniform(-imp.jitter, imp.jitter) if imp.jitter else 0.0)
        if imp.loss and self._rng.random() < imp.loss:
            self.stats.stalled += 1
            extra += imp.stall
        return max(0.0, extra)

    async def _send(self, queue: asyncio.Queue[tuple[float, bytes] | None],
                    writer: asyncio.StreamWriter) -> None:
        with contextlib.suppress(OSError):
            while (item := await queue.get()) is not None:
                release, data = item
                wait = release - time.monotonic()
                if wait > 0:
                    await asyncio.sleep(wait)
                self.stats.forwarded += len(data)
                writer.write(data)
                await writer.drain()


class _UdpSide(asyncio.DatagramProtocol):
    def __init__(self, relay: UdpRelay) -> None:
        self.relay = relay

    def datagram_received(self, data: bytes, addr: tuple[object, int]) -> None:
        self.relay._on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        pass  # ECONNREFUSED for an earlier send: UDP just drops it


class UdpRelay:
    """One UDP port in the middle of a MAVLink link (vehicle <-> agent), droppable."""

    def __init__(self, listen_port: int, forward_port: int) -> None:
        self.listen_port, self.forward = listen_port, (HOST, forward_port)
        self.stats = RelayStats()
        self._drop_until = 0.0
        self._back: tuple[str, int] | None = None
        self._transport: asyncio.DatagramTransport | None = None
        self._thread = _LoopThread("udp-relay")
        try:
            self._thread.run(self._start())
        except BaseException:
            self._thread.stop()
            raise

    async def _start(self) -> None:
        loop = asyncio.get_running_loop()
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: _UdpSide(self), local_addr=(HOST, self.listen_port)
        )

    def drop(self, seconds: float) -> None:
        """Discard every datagram, both ways, for `seconds` from now."""
        self._drop_until = time.monotonic() + seconds
        self.stats.cuts += 1

    def restore(self) -> None:
        self._drop_until = 0.0

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        to_forward = addr != self.forward
        if to_forward:
            self._back = addr
        if time.monotonic() < self._drop_until:
            self.stats.dropped += 1
            return
        target = self.forward if to_forward else self._back
        if target is None or self._transport is None:
            return
        self.stats.forwarded += 1  # before the send: a reader may look as soon as it lands
        self._transport.sendto(data, target)

    def close(self) -> None:
        if self._transport is not None:
            self._thread.call(self._transport.close)
        self._thread.stop()

    def __enter__(self) -> UdpRelay:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
