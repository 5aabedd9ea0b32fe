"""The dashboard's web server: the page, a websocket of snapshots, the command endpoint.

aiohttp serves HTTP and websockets from one asyncio server on the station's own loop (no
thread, no second process). Every request must carry the run's token (the page's URL has
it as `?token=`; the page sends it back as the `X-Dashboard-Token` header or `token`
query): none is refused with 401, a wrong one with 403, both counted in `refused`. The
websocket pushes one snapshot (JSON, `snapshot.as_json`) every 1 / push_hz s.

The token must carry at least 128 bits (`check_token`: 22 or more URL-safe characters), and
the server listens beyond loopback only over TLS (`tls_context`: https and wss) or when
told so explicitly (`bind_problem`; `mission run --dashboard-insecure-bind`, loud): on
plain HTTP anyone on that network who sees one request has the token, and the swarm.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import re
import secrets
import ssl
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from visswarm_fly.errors import InputError
from visswarm_fly.ground.operator_requests import CommandResult, DashboardCommand, parse_command
from visswarm_fly.ground.snapshot import Snapshot, as_json
from visswarm_fly.json_value import JsonValue

if TYPE_CHECKING:  # aiohttp is imported when the dashboard starts, not with this module
    from aiohttp import web

TOKEN_HEADER = "X-Dashboard-Token"
PUSH_HZ = 10.0
MIN_TOKEN_BITS = 128
_URL_SAFE = re.compile(r"^[A-Za-z0-9_-]*$")  # 6 bits a character (base64url)
INSECURE_BIND = "--dashboard-insecure-bind"
INSECURE_BIND_WARNING = (
    "WARNING: the dashboard listens beyond loopback without TLS (--dashboard-insecure-bind):"
    " anyone on that network who sees one request has its token and can command the swarm"
)


def new_token() -> str:
    """A random token for one run (128 bits, URL-safe)."""
    return secrets.token_urlsafe(16)


def check_token(token: str, where: str = "dashboard token") -> str:
    """`token` if it is URL-safe and carries at least MIN_TOKEN_BITS (6 bits a character,
    so 22 characters or more); InputError naming `where` otherwise."""
    if not _URL_SAFE.match(token):
        raise InputError(f"{where}: not URL-safe (A-Z a-z 0-9 _ - only)")
    if len(token) * 6 < MIN_TOKEN_BITS:
        raise InputError(
            f"{where}: {len(token)} characters carry under {MIN_TOKEN_BITS} bits"
            f" (at least {-(-MIN_TOKEN_BITS // 6)}, e.g. python -c 'import secrets;"
            " print(secrets.token_urlsafe(16))')"
        )
    return token


def is_loopback(host: str) -> bool:
    """Whether `host` (an address or name as given to --dashboard) is this machine's
    loopback only: `localhost` or a loopback address (any other name is not)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def bind_problem(host: str, tls: bool, insecure_bind: bool) -> str | None:
    """Why the dashboard must not listen on `host` (None: it may): beyond loopback it
    needs TLS, or the explicit `insecure_bind`."""
    if is_loopback(host) or tls or insecure_bind:
        return None
    return (
        f"listening beyond loopback needs TLS (--dashboard-cert and --dashboard-key), or"
        f" {INSECURE_BIND} to serve plain HTTP there anyway"
    )


def tls_context(cert: Path, key: Path) -> ssl.SSLContext:
    """A server TLS context (TLS 1.2+) with the certificate chain `cert` and its `key`
    (PEM); InputError naming the file that does not load."""
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    for path, flag in ((cert, "--dashboard-cert"), (key, "--dashboard-key")):
        if not Path(path).is_file():
            raise InputError(f"{path}: {flag}: no such file")
    try:
        context.load_cert_chain(str(cert), str(key))
    except (ssl.SSLError, OSError) as error:
        raise InputError(
            f"{cert}: --dashboard-cert/--dashboard-key: does not load with {key}"
            f" ({getattr(error, 'reason', None) or error})"
        ) from None
    return context


class DashboardServer:
    """Serves `page` and feeds it `snapshot()`; button presses go to `command(...)`."""

    def __init__(
        self,
        page: str,
        snapshot: Callable[[], Snapshot],
        command: Callable[[DashboardCommand], CommandResult],
        ids: tuple[int, ...],
        token: str,
        push_hz: float = PUSH_HZ,
    ) -> None:
        self.page = page
        self.snapshot = snapshot
        self.command = command
        self.ids = ids
        self.token = check_token(token)
        self.period = 1.0 / push_hz
        self.refused: Counter[str] = Counter()  # requests refused, by reason
        self.url = ""
        self._runner: web.AppRunner | None = None
        self._sockets: set[web.WebSocketResponse] = set()
        self.on_close: list[Callable[[], None]] = []  # called once the server has stopped

    # ------------------------------------------------------------------ checks

    def _check(self, request: web.Request) -> None:
        from aiohttp import web

        given = request.headers.get(TOKEN_HEADER) or request.query.get("token")
        if not given:
            self.refused["no_token"] += 1
            raise web.HTTPUnauthorized(text="the dashboard's token is missing")
        if not hmac.compare_digest(given.encode(), self.token.encode()):
            self.refused["bad_token"] += 1
            raise web.HTTPForbidden(text="wrong token")

    # ------------------------------------------------------------------ handlers

    async def _page(self, request: web.Request) -> web.Response:
        from aiohttp import web

        self._check(request)
        return web.Response(text=self.page, content_type="text/html",
                            headers={"Cache-Control": "no-store"})

    async def _snapshot(self, request: web.Request) -> web.Response:
        from aiohttp import web

        self._check(request)
        return web.json_response(as_json(self.snapshot()))

    async def _command(self, request: web.Request) -> web.Response:
        from aiohttp import web

        self._check(request)
        body: JsonValue
        try:
            body = await request.json()  # what json.loads gives: parse_command checks it
        except (ValueError, UnicodeDecodeError):
            body = None
        parsed = parse_command(body, self.ids)
        if isinstance(parsed, str):
            self.refused["bad_command"] += 1
            return web.json_response({"accepted": False, "detail": parsed}, status=400)
        result = self.command(parsed)
        return web.json_response({"accepted": result.accepted, "detail": result.detail})

    async def _socket(self, request: web.Request) -> web.WebSocketResponse:
        from aiohttp import web

        self._check(request)
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        self._sockets.add(ws)
        try:
            while not ws.closed:
                text = json.dumps(as_json(self.snapshot()), allow_nan=False)
                await ws.send_str(text)
                await asyncio.sleep(self.period)
        except (ConnectionError, RuntimeError, asyncio.CancelledError):
            pass
        finally:
            self._sockets.discard(ws)
        return ws

    # ------------------------------------------------------------------ life

    async def start(self, host: str, port: int, tls: ssl.SSLContext | None = None) -> str:
        """Listen on host:port (over TLS with `tls`); the page's URL (with the token)."""
        from aiohttp import web

        app = web.Application()
        app.router.add_get("/", self._page)
        app.router.add_get("/api/snapshot", self._snapshot)
        app.router.add_post("/api/command", self._command)
        app.router.add_get("/ws", self._socket)
        runner = self._runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await runner.setup()
        site = web.TCPSite(runner, host, port, ssl_context=tls)
        await site.start()
        shown = f"[{host}]" if ":" in host else host
        scheme = "https" if tls is not None else "http"
        self.url = f"{scheme}://{shown}:{port}/?token={self.token}"
        return self.url

    async def close(self) -> None:
        for ws in list(self._sockets):
            with contextlib.suppress(Exception):
                await ws.close()
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None
        for callback in self.on_close:
            callback()
        self.on_close.clear()


__all__ = [
    "INSECURE_BIND_WARNING", "TOKEN_HEADER", "DashboardServer", "bind_problem", "check_token",
    "new_token", "tls_context",
]
