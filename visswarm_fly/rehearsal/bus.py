"""The network between a rehearsal's nodes, in memory: the part of a Zenoh session that the
FADAR exchange, the command channel, the status publisher, the revocation feed and the
ground station's link use, on one event loop and its (virtual) time.

Each node opens a `BusSession` (`Bus.session(name, its loop)`): puts, publishers, subscribers (key
expressions with `*` and `**`), liveliness tokens and their subscribers, and liveliness
queries. A put reaches every other node's matching subscribers after the link's delay
(`LinkModel`: delay, uniform ± jitter, loss; drawn from the bus's own seeded generator, in
the order the puts happen) and the sender's own at once unless they asked for remote
samples only, as Zenoh's `allowed_origin=Locality.REMOTE`. Faults cut links:
`cut(a, b)` (a partition, both ways) and `down(name)` (a dead or frozen node: nothing in,
nothing out). A session that closes, or a node whose links are all cut for longer than
the lease (`LEASE_S`, as Zenoh's), takes its liveliness tokens with it for those who can
no longer reach it; they come back when the link does.

Samples look like Zenoh's where the receivers read them: `key_expr` (str() gives the
key), `payload.to_bytes()`, `kind` (zenoh.SampleKind PUT or DELETE).
"""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVarTuple, Unpack

import numpy as np
import zenoh

from visswarm_fly.fadar.session_port import SampleHandler
from visswarm_fly.rehearsal.virtual_loop import World

__all__ = ["Bus", "BusSession", "LinkModel", "key_matches"]

LEASE_S = 10.0  # s: Zenoh's default lease; a peer unheard this long has lost its tokens

_Ts = TypeVarTuple("_Ts")


@functools.lru_cache(maxsize=65536)
def key_matches(expression: str, key: str) -> bool:
    """Whether `key` matches the key expression (`*`: one chunk, `**`: any number)."""
    return _match(expression.split("/"), key.split("/"))


def _match(pattern: list[str], chunks: list[str]) -> bool:
    if not pattern:
        return not chunks
    head, rest = pattern[0], pattern[1:]
    if head == "**":
        return any(_match(rest, chunks[k:]) for k in range(len(chunks) + 1))
    if not chunks:
        return False
    return (head == "*" or head == chunks[0]) and _match(rest, chunks[1:])


def _soon(loop: asyncio.AbstractEventLoop, fn: Callable[[Unpack[_Ts]], object], *args: *_Ts,
          delay: float = 0.0) -> None:
    """Schedule a delivery on a node's loop (none for a node whose loop is closed)."""
    if loop.is_closed():
        return
    if delay > 0.0:
        loop.call_later(delay, fn, *args)
    else:
        loop.call_soon(fn, *args)


@dataclass(frozen=True)
class LinkModel:
    """A link between two nodes: `delay` s plus uniform ±`jitter` s, `loss` a fraction.

    `ordered`: what is sent arrives in the order it was sent (a TCP stream: a message
    never overtakes the one before it). `stall` > 0 s: a lost message is not dropped but
    arrives `stall` s late, and what follows waits behind it (TCP's retransmission and
    head-of-line blocking; implies `ordered`)."""

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    ordered: bool = False
    stall: float = 0.0


class _Payload:
    __slots__ = ("_data",)

    def __init__(self, data: bytes) -> None:
        self._data = data

    def __len__(self) -> int:  # as zenoh.ZBytes: the size, without copying
        return len(self._data)

    def to_bytes(self) -> bytes:
        return self._data


class Sample:
    """What a subscriber's callback gets (the fields the receivers read)."""

    __slots__ = ("key_expr", "kind", "payload")

    def __init__(self, key: str, data: bytes, kind: zenoh.SampleKind) -> None:
        self.key_expr = key
        self.payload = _Payload(data)
        self.kind = kind


class _Reply:
    __slots__ = ("ok",)

    def __init__(self, sample: Sample) -> None:
        self.ok = sample


@dataclass
class _Subscriber:
    session: BusSession
    expression: str
    callback: SampleHandler
    remote_only: bool
    liveliness: bool
    alive: bool = True
    known: dict[int, str] | None = None  # liveliness: token serial -> key, as told

    def undeclare(self) -> None:
        self.alive = False


class _Publisher:
    def __init__(self, session: BusSession, key: str) -> None:
        self.session = session
        self.key = key

    def put(self, payload: bytes) -> None:
        self.session.put(self.key, payload)

    def undeclare(self) -> None:
        pass


class _Token:
    def __init__(self, session: BusSession, key: str, serial: int) -> None:
        self.session = session
        self.key = key
        self.serial = serial  # the order tokens were declared in: the order they are told

    def undeclare(self) -> None:
        self.session.bus.drop_token(self)


class _Liveliness:
    def __init__(self, session: BusSession) -> None:
        self.session = session

    def declare_token(self, key: str) -> _Token:
        return self.session.bus.add_token(self.session, key)

    def declare_subscriber(
        self, expression: str, callback: SampleHandler, history: bool | None = False
    ) -> _Subscriber:
        sub = _Subscriber(self.session, expression, callback, False, liveliness=True)
        self.session.bus.subscribe(sub, bool(history))
        return sub

    def get(self, key: str, timeout: float | None = 0.0) -> list[_Reply]:
        """The tokens matching `key` that this node can reach now (answered at once)."""
        return [_Reply(Sample(t.key, b"", zenoh.SampleKind.PUT))
                for t in self.session.bus.visible_tokens(self.session)
                if key_matches(key, t.key)]


class BusSession:
    """One node's session on the bus (the subset of `zenoh.Session` the project uses);
    its subscribers' callbacks run on `loop`, the node's own."""

    def __init__(self, bus: Bus, name: str, loop: asyncio.AbstractEventLoop) -> None:
        self.bus = bus
        self.name = name
        self.loop = loop
        self.closed = False
        self._liveliness = _Liveliness(self)

    def put(self, key: str, payload: bytes, *,
            congestion_control: zenoh.CongestionControl | None = None,
            priority: zenoh.Priority | None = None, express: bool | None = None) -> None:
        """Zenoh's options are taken; they change nothing on the bus."""
        if not self.closed:
            self.bus.publish(self, key, bytes(payload))

    def declare_publisher(self, key: str, *,
                          congestion_control: zenoh.CongestionControl | None = None,
                          priority: zenoh.Priority | None = None,
                          express: bool | None = None) -> _Publisher:
        return _Publisher(self, key)

    def declare_subscriber(self, expression: str, callback: SampleHandler, *,
                           allowed_origin: zenoh.Locality | None = None) -> _Subscriber:
        remote_only = allowed_origin == zenoh.Locality.REMOTE
        sub = _Subscriber(self, expression, callback, remote_only, liveliness=False)
        self.bus.subscribe(sub, history=False)
        return sub

    def liveliness(self) -> _Liveliness:
        return self._liveliness

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.bus.close_session(self)


class Bus:
    """Every node's session, the links between them and the faults on them."""

    def __init__(self, world: World, seed: int = 0) -> None:
        self.world = world
        self.loop = world.node("network")  # the lease timers run here
        self.rng = np.random.default_rng(seed)
        self.default_link = LinkModel()
        self.links: dict[tuple[str, str], LinkModel] = {}
        self.sessions: list[BusSession] = []
        self.subscribers: list[_Subscriber] = []
        self.tokens: list[_Token] = []
        self._cut: set[frozenset[str]] = set()
        self._down: set[str] = set()
        self._since: dict[str | frozenset[str], float] = {}  # node or pair -> unreachable since
        self._serial = 0
        self._routes: dict[str, list[_Subscriber]] = {}  # key -> its data subscribers
        self._stalled: set[str] = set()
        self.delivered = 0
        self.lost = 0
        self.stalled = 0
        self._last_arrival: dict[tuple[str, str], float] = {}  # ordered links: world s

    # ------------------------------------------------------------------ nodes and faults

    def session(self, name: str, loop: asyncio.AbstractEventLoop) -> BusSession:
        s = BusSession(self, name, loop)
        self.sessions.append(s)
        return s

    def link(self, a: str, b: str) -> LinkModel:
        return self.links.get((a, b), self.default_link)

    def reachable(self, a: str, b: str) -> bool:
        return a == b or (a not in self._down and b not in self._down
                          and not (self._cut and frozenset((a, b)) in self._cut))

    def cut(self, a: str, b: str) -> None:
        """No message between `a` and `b` either way; their tokens lapse after the lease."""
        pair = frozenset((a, b))
        self._cut.add(pair)
        self._since.setdefault(pair, self.world.now)
        self.loop.call_later(LEASE_S, self._refresh_tokens)

    def mend(self, a: str, b: str) -> None:
        pair = frozenset((a, b))
        self._cut.discard(pair)
        self._since.pop(pair, None)
        self._refresh_tokens()

    def down(self, name: str) -> None:
        """Nothing reaches `name` and nothing leaves it (a frozen process: its sockets stay
        open); its tokens lapse for the others after the lease."""
        self._down.add(name)
        self._since.setdefault(name, self.world.now)
        self.loop.call_later(LEASE_S, self._refresh_tokens)

    def stall(self, name: str) -> None:
        """`name` stops answering (a frozen process): what is sent to it waits in its
        sockets, but its tokens lapse for the others if it stays silent past the lease."""
        self._stalled.add(name)
        self._since.setdefault(name, self.world.now)
        self.loop.call_later(LEASE_S, self._refresh_tokens)

    def unstall(self, name: str) -> None:
        self._stalled.discard(name)
        if name not in self._down:
            self._since.pop(name, None)
        self._refresh_tokens()

    def up(self, name: str) -> None:
        self._down.discard(name)
        self._since.pop(name, None)
        self._refresh_tokens()

    # ------------------------------------------------------------------ data

    def subscribe(self, sub: _Subscriber, history: bool) -> None:
        self.subscribers.append(sub)
        self._routes.clear()
        if sub.liveliness:
            sub.known = {} if history else {
                t.serial: t.key for t in self._tokens_for(sub)}
            self._tell(sub)

    def publish(self, sender: BusSession, key: str, payload: bytes) -> None:
        route = self._routes.get(key)
        if route is None:  # the subscribers of this key, until one is added or a node goes
            route = [s for s in self.subscribers
                     if not s.liveliness and key_matches(s.expression, key)]
            self._routes[key] = route
        sample = Sample(key, payload, zenoh.SampleKind.PUT)  # read-only: one for all
        for sub in route:
            if not sub.alive:
                continue
            receiver = sub.session.name
            if receiver == sender.name:
                if not sub.remote_only:
                    _soon(sub.session.loop, self._call, sub, sample)
                continue
            if not self.reachable(sender.name, receiver):
                continue
            model = self.link(sender.name, receiver)
            delay = model.delay
            if model.loss > 0.0 and self.rng.random() < model.loss:
                if model.stall <= 0.0:
                    self.lost += 1
                    continue
                self.stalled += 1
                delay += model.stall
            if model.jitter > 0.0:
                delay += self.rng.uniform(-model.jitter, model.jitter)
            delay = delay if delay > 0.0 else 0.0  # max(0.0, delay), for every message
            if model.ordered or model.stall > 0.0:
                pair = (sender.name, receiver)
                now = self.world.now
                delay = max(delay, self._last_arrival.get(pair, now) - now)
                self._last_arrival[pair] = now + delay
            _soon(sub.session.loop, self._arrive, sender.name, sub, sample, delay=delay)

    def _arrive(self, sender: str, sub: _Subscriber, sample: Sample) -> None:
        if self.reachable(sender, sub.session.name):  # a cut while it was on its way
            self._call(sub, sample)

    def _call(self, sub: _Subscriber, sample: Sample) -> None:
        if sub.alive and not sub.session.closed:
            self.delivered += 1
            sub.callback(sample)

    # ------------------------------------------------------------------ liveliness

    def add_token(self, session: BusSession, key: str) -> _Token:
        self._serial += 1
        token = _Token(session, key, self._serial)
        self.tokens.append(token)
        self._refresh_tokens()
        return token

    def drop_token(self, token: _Token) -> None:
        if token in self.tokens:
            self.tokens.remove(token)
        self._refresh_tokens()

    def close_session(self, session: BusSession) -> None:
        self.tokens = [t for t in self.tokens if t.session is not session]
        for sub in self.subscribers:
            if sub.session is session:
                sub.alive = False
        self.subscribers = [s for s in self.subscribers if s.alive]
        self._routes.clear()
        self._refresh_tokens()

    def visible_tokens(self, viewer: BusSession) -> list[_Token]:
        """The tokens `viewer` sees: its own, and those of nodes it has heard within the
        lease (a cut or a node gone down takes them away only after LEASE_S)."""
        return [t for t in self.tokens if self._in_lease(viewer.name, t.session.name)]

    def _in_lease(self, a: str, b: str) -> bool:
        if a == b or (self.reachable(a, b) and not ({a, b} & self._stalled)):
            return True
        since = self._unreachable_since(a, b)
        return since is not None and self.world.now - since < LEASE_S

    def _unreachable_since(self, a: str, b: str) -> float | None:
        times = [self._since.get(k) for k in (a, b, frozenset((a, b)))]
        known = [t for t in times if t is not None]
        return min(known) if known else None

    def _tokens_for(self, sub: _Subscriber) -> list[_Token]:
        return [t for t in self.visible_tokens(sub.session) if key_matches(sub.expression, t.key)]

    def _tell(self, sub: _Subscriber) -> None:
        """PUT for each token `sub` now sees and was not told of, DELETE for each gone."""
        assert sub.known is not None
        visible = {t.serial: t.key for t in self._tokens_for(sub)}
        for serial in sorted(set(sub.known) - set(visible)):
            key = sub.known.pop(serial)
            _soon(sub.session.loop, self._call, sub, Sample(key, b"", zenoh.SampleKind.DELETE))
        for serial in sorted(set(visible) - set(sub.known)):
            sub.known[serial] = visible[serial]
            sample = Sample(visible[serial], b"", zenoh.SampleKind.PUT)
            _soon(sub.session.loop, self._call, sub, sample)

    def _refresh_tokens(self) -> None:
        for sub in list(self.subscribers):
            if sub.alive and sub.liveliness:
                self._tell(sub)
