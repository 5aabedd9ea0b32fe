"""The dashboard's web server: the page, a websocket of snapshots, the command endpoint.

aiohttp serves HTTP and websockets from one asyncio server on the station's own loop (no
thread, no second process). Every request must carry the run's token (the page's URL has
it as `?token=`; the page sends it back as the `X-Dashboard-Token` header or `token`
query): none is refused with 401, a wrong one with 403, both counted in `refused`. The
websocket pushes one snapshot (JSON, `snapshot.as_json`) every 1 / push_hz s.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import secrets
from collections import Counter
from collections.abc import Callable
from typing import Any

from visswarm_fly.dashboard.commands import CommandResult, DashboardCommand, parse_command
from visswarm_fly.dashboard.snapshot import Snapshot, as_json

TOKEN_HEADER = "X-Dashboard-Token"
PUSH_HZ = 10.0


def new_token() -> str:
    """A random token for one run (128 bits, URL-safe)."""
    return secrets.token_urlsafe(16)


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
        self.token = token
        self.period = 1.0 / push_hz
        self.refused: Counter[str] = Counter()  # requests refused, by reason
        self.url = ""
        self._runner: Any = None
        self._sockets: set[Any] = set()
        self.on_close: list[Callable[[], None]] = []  # called once the server has stopped

    # ------------------------------------------------------------------ checks

    def _check(self, request: Any) -> None:
        from aiohttp import web

        given = request.headers.get(TOKEN_HEADER) or request.query.get("token")
        if not given:
            self.refused["no_token"] += 1
            raise web.HTTPUnauthorized(text="the dashboard's token is missing")
        if not hmac.compare_digest(given.encode(), self.token.encode()):
            self.refused["bad_token"] += 1
            raise web.HTTPForbidden(text="wrong token")

    # ------------------------------------------------------------------ handlers

    async def _page(self, request: Any) -> Any:
        from aiohttp import web

        self._check(request)
        return web.Response(text=self.page, content_type="text/html",
                            headers={"Cache-Control": "no-store"})  # fmt: skip

    async def _snapshot(self, request: Any) -> Any:
        from aiohttp import web

        self._check(request)
        return web.json_response(as_json(self.snapshot()))

    async def _command(self, request: Any) -> Any:
        from aiohttp import web

        self._check(request)
        try:
            body = await request.json()
        except (ValueError, UnicodeDecodeError):
            body = None
        parsed = parse_command(body, self.ids)
        if isinstance(parsed, str):
            self.refused["bad_command"] += 1
            return web.json_response({"accepted": False, "detail": parsed}, status=400)
        result = self.command(parsed)
        return web.json_response({"accepted": result.accepted, "detail": result.detail})

    async def _socket(self, request: Any) -> Any:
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

    async def start(self, host: str, port: int) -> str:
        """Listen on host:port; the page's URL (with the token)."""
        from aiohttp import web

        app = web.Application()
        app.router.add_get("/", self._page)
        app.router.add_get("/api/snapshot", self._snapshot)
        app.router.add_post("/api/command", self._command)
        app.router.add_get("/ws", self._socket)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, host, port)
        await site.start()
        shown = f"[{host}]" if ":" in host else host
        self.url = f"http://{shown}:{port}/?token={self.token}"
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


__all__ = ["TOKEN_HEADER", "DashboardServer", "new_token"]
