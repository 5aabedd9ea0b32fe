"""Serving a running `MissionStation` on the live dashboard: its address, token, TLS and
URL file; the snapshots and commands come from `ground.station_feed`."""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from visswarm_fly.dashboard.page import dashboard_page
from visswarm_fly.dashboard.server import (
    INSECURE_BIND_WARNING,
    DashboardServer,
    bind_problem,
    check_token,
    is_loopback,
    new_token,
    tls_context,
)
from visswarm_fly.errors import InputError
from visswarm_fly.ground.station_feed import station_command, station_snapshot

if TYPE_CHECKING:
    from visswarm_fly.dashboard.server import DashboardServer
    from visswarm_fly.ground.station import MissionStation

URL_FILE = "dashboard.url"
TOKEN_ENV = "VISSWARM_DASHBOARD_TOKEN"  # set by `demo --dashboard`, which prints the URL


def parse_address(text: str) -> tuple[str, int]:
    """`[HOST:]PORT` as (host, port); the host is 127.0.0.1 (loopback) unless given."""
    host, _, port_text = text.rpartition(":")
    host = host.strip("[]") or "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        raise InputError(f"--dashboard: {text!r}: must be [HOST:]PORT, e.g. 8080") from None
    if not 1 <= port <= 65535:
        raise InputError(f"--dashboard: {text!r}: port must be 1..65535")
    return host, port


def dashboard_url(address: str, token: str, tls: bool = False) -> str:
    """The page's URL for `address` ([HOST:]PORT) and `token` (https with `tls`)."""
    host, port = parse_address(address)
    shown = f"[{host}]" if ":" in host else host
    return f"{'https' if tls else 'http'}://{shown}:{port}/?token={token}"


@dataclass(frozen=True)
class DashboardBind:
    """How the dashboard may listen: over TLS (certificate and key PEM files), or beyond
    loopback on plain HTTP only if `insecure_bind` (`--dashboard-insecure-bind`)."""

    tls: tuple[Path, Path] | None = None
    insecure_bind: bool = False

    @classmethod
    def of(cls, args: argparse.Namespace) -> DashboardBind:
        """From `--dashboard-cert`, `--dashboard-key` (both or neither: InputError) and
        `--dashboard-insecure-bind`."""
        cert = getattr(args, "dashboard_cert", None)
        key = getattr(args, "dashboard_key", None)
        if cert is not None and key is None:
            raise InputError("--dashboard-cert: needs --dashboard-key too")
        if key is not None and cert is None:
            raise InputError("--dashboard-key: needs --dashboard-cert too")
        tls = (Path(cert), Path(key)) if cert is not None and key is not None else None
        return cls(tls, bool(getattr(args, "dashboard_insecure_bind", False)))


async def open_dashboard(
    address: str, station: MissionStation, bind: DashboardBind | None = None
) -> DashboardServer:
    """Start the dashboard of `station` on `address` ([HOST:]PORT); print its URL.
    InputError: a non-loopback host without TLS or `bind.insecure_bind`, a token (from
    TOKEN_ENV) under 128 bits, TLS files that do not load, an address it cannot take."""
    bind = bind or DashboardBind()
    host, port = parse_address(address)
    problem = bind_problem(host, bind.tls is not None, bind.insecure_bind)
    if problem is not None:
        raise InputError(f"--dashboard: {address}: {problem}")
    given = os.environ.get(TOKEN_ENV)
    token = check_token(given, TOKEN_ENV) if given else new_token()
    tls = tls_context(*bind.tls) if bind.tls is not None else None
    server = DashboardServer(
        dashboard_page(), lambda: station_snapshot(station), station_command(station),
        station.ids, token,
    )
    try:
        url = await server.start(host, port, tls)
    except OSError as error:  # in use, or not an address of this machine: before take-off
        await server.close()
        raise InputError(
            f"--dashboard: {address}: cannot listen: {error.strerror or error}"
        ) from None
    if tls is None and not is_loopback(host):
        print(INSECURE_BIND_WARNING, file=sys.stderr, flush=True)
        station.say(INSECURE_BIND_WARNING)
    print(f"dashboard: {url}", flush=True)
    # A terminal's live table redraws over that line: the URL is also in its events (the
    # screen only, not ground.log) and in <run dir>/dashboard.url (owner only, while it runs).
    station.events.append(f"dashboard: {url}")
    scheme = "https" if tls is not None else "http"
    station.say(f"dashboard on {scheme}://{host}:{port}/ (URL with the token: dashboard.url)")
    path = station.options.out_dir / URL_FILE
    path.touch(mode=0o600)
    path.chmod(0o600)
    path.write_text(url + "\n", encoding="utf-8")
    server.on_close.append(lambda: path.unlink(missing_ok=True))
    return server


__all__ = [
    "TOKEN_ENV", "URL_FILE", "DashboardBind", "dashboard_url", "open_dashboard", "parse_address",
]
