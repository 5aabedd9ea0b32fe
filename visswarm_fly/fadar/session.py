"""Opening a Zenoh session from explicit settings (no surprises from the environment).

Peer mode, explicit `listen` and `connect` endpoint lists, multicast scouting OFF by
default (a swarm must not pick up another swarm's peers on the same network), and a fast
connect retry so that a peer that starts later is still joined within about a second:
Zenoh keeps retrying every `connect` endpoint in the background (1.x default backoff is
1 s doubling to 4 s; we use 0.25 s doubling to 1 s). For real networks (a router, TLS,
access control) pass a Zenoh JSON5 config file instead: it is used as given, and only the
endpoints given explicitly on top of it are added.

Loopback layout of the demo and the tests (base port B, agents 1..N):

    ground station  listens tcp/127.0.0.1:B        connects to every agent
    agent k         listens tcp/127.0.0.1:B+k      connects to B and every B+j, j != k

Everyone connects to everyone, so the mesh is complete whoever starts first; two peers
that both connect to each other end up with one transport (Zenoh deduplicates by id).
`loopback_settings(base, me, n)` builds exactly these settings.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from visswarm_fly.errors import InputError
from visswarm_fly.fadar.session_port import Session
from visswarm_fly.json_value import JsonValue

if TYPE_CHECKING:  # the Config's type only: importing zenoh costs start-up time
    import zenoh


@dataclass(frozen=True)
class ZenohSettings:
    """How to join the Zenoh network.

    `listen`/`connect`: Zenoh endpoints such as "tcp/127.0.0.1:7447". `config_file`: a
    Zenoh JSON5 config used as the base (then `mode` and `multicast_scouting` are left
    as the file says unless the file leaves them out). `config_overrides`: (Zenoh config
    path, JSON value) pairs inserted last, over everything else: how TLS and access
    control are added (`visswarm_fly.security.zenoh_config.secure_settings`).
    """

    mode: Literal["peer", "client", "router"] = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    config_file: str | None = None
    retry_init_ms: int = 250
    retry_max_ms: int = 1000
    config_overrides: tuple[tuple[str, str], ...] = ()


def loopback_settings(base_port: int, me: int, agents: int) -> ZenohSettings:
    """The demo's loopback layout: `me` = 0 for the ground station, k for agent k (1..agents)."""

    def endpoint(k: int) -> str:
        return f"tcp/127.0.0.1:{base_port + k}"

    return ZenohSettings(
        listen=(endpoint(me),),
        connect=tuple(endpoint(k) for k in range(agents + 1) if k != me),
    )


def build_config(settings: ZenohSettings) -> zenoh.Config:
    """The `zenoh.Config` for `settings` (InputError for an unreadable config file)."""
    import zenoh

    if settings.config_file:
        path = Path(settings.config_file)
        try:
            config = zenoh.Config.from_file(str(path))
        except Exception as error:  # zenoh raises its own ZError with the parse problem
            raise InputError(f"{path}: zenoh config: {error}") from error
        from_file = True
    else:
        config = zenoh.Config()
        from_file = False

    def unset(key: str) -> bool:
        return _get_json(config, key) in (None, [], "")

    if not from_file or unset("mode"):
        config.insert_json5("mode", json.dumps(settings.mode))
    if not from_file:
        config.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast_scouting))
        retry = {
            "period_init_ms": settings.retry_init_ms,
            "period_max_ms": settings.retry_max_ms,
            "period_increase_factor": 2,
        }
        config.insert_json5("connect/retry", json.dumps(retry))
    if settings.listen:
        config.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
    if settings.connect:
        found = _get_json(config, "connect/endpoints") or []
        if not isinstance(found, list | dict | str):  # as list() would refuse it
            raise TypeError(f"{type(found).__name__!r} object is not iterable")
        existing: list[JsonValue] = list(found)
        config.insert_json5("connect/endpoints", json.dumps(existing + list(settings.connect)))
    for key, value in settings.config_overrides:
        try:
            config.insert_json5(key, value)
        except Exception as error:  # zenoh's ZError names the bad key or value
            raise InputError(f"zenoh config: {key}: {error}") from error
    return config


def _get_json(config: zenoh.Config, key: str) -> JsonValue:
    """The value at `key` of a zenoh.Config as Python (None if the key is unknown)."""
    try:
        return json.loads(config.get_json(key))
    except Exception:  # zenoh raises for keys it does not know
        return None


def open_session(settings: ZenohSettings) -> Session:
    """Open a `zenoh.Session` (blocking, ~0.5 s when some connect endpoint is not up yet).

    Call it from a thread (`asyncio.to_thread`) inside an event loop. ALWAYS close it
    with `session.close()` (in a `finally`): a session left open with a Python-callback
    subscriber makes the interpreter hang at exit (eclipse-zenoh 1.10; an `atexit` close
    does not help). Every declaration made on it goes with it.
    """
    import zenoh

    return zenoh.open(build_config(settings))
