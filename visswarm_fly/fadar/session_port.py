"""The Zenoh session as the project uses it: a typed port with two implementations.

`zenoh.Session` (`fadar.session.open_session`: the real network) and the rehearsal's
in-memory `rehearsal.bus.BusSession` (virtual time) both satisfy `Session`. Only the calls
the project makes are here: put, a publisher, subscribers (callbacks run on Zenoh's threads
for a real session: never block in them), liveliness tokens and their query, close.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:  # the options' types only: importing zenoh starts nothing, but costs time
    import zenoh


class Payload(Protocol):
    """A sample's bytes (`zenoh.ZBytes`)."""

    def __len__(self) -> int: ...
    def to_bytes(self) -> bytes: ...


class ReceivedSample(Protocol):
    """What a subscriber's callback reads of a sample: its key (`str()` of it), its bytes
    and its kind (`zenoh.SampleKind`: PUT, or DELETE when a liveliness token goes)."""

    @property
    def key_expr(self) -> object: ...
    @property
    def payload(self) -> Payload: ...
    @property
    def kind(self) -> object: ...


SampleHandler = Callable[[ReceivedSample], None]


class Declared(Protocol):
    """A subscriber or a liveliness token: gone when undeclared (or with its session)."""

    def undeclare(self) -> None: ...


class Publisher(Protocol):
    def put(self, payload: bytes, /) -> object: ...
    def undeclare(self) -> None: ...


class Reply(Protocol):
    """One answer of a liveliness query: `ok` is the sample (None: an error reply)."""

    @property
    def ok(self) -> ReceivedSample | None: ...


class Liveliness(Protocol):
    def declare_token(self, key: str, /) -> Declared: ...
    def declare_subscriber(self, key: str, handler: SampleHandler, /, *,
                           history: bool | None = ...) -> Declared: ...
    def get(self, key: str, /, *, timeout: float | int | None = ...) -> Iterable[Reply]: ...


class Session(Protocol):
    """Keys and payloads as `fadar.keys` and `fadar.codec` make them; the options are
    Zenoh's (`zenoh.CongestionControl`, `zenoh.Priority`, `zenoh.Locality`)."""

    def put(self, key: str, payload: bytes, /, *,
            congestion_control: zenoh.CongestionControl | None = ...,
            priority: zenoh.Priority | None = ..., express: bool | None = ...) -> object: ...
    def declare_publisher(self, key: str, /, *,
                          congestion_control: zenoh.CongestionControl | None = ...,
                          priority: zenoh.Priority | None = ...,
                          express: bool | None = ...) -> Publisher: ...
    def declare_subscriber(self, key: str, handler: SampleHandler, /, *,
                           allowed_origin: zenoh.Locality | None = ...) -> Declared: ...
    def liveliness(self) -> Liveliness: ...
    def close(self) -> object: ...


__all__ = ["Declared", "Liveliness", "Payload", "Publisher", "ReceivedSample", "Reply",
           "SampleHandler", "Session"]
