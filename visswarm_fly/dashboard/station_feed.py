"""The dashboard wired to a running `MissionStation`: a snapshot of it, commands into it.

Reads the station's public state (its link's latest poses and statuses, its steps and
sequencer, its phase and events) and calls what its own Ctrl-C handling calls (`land_all`,
`hold_all`) or its link's `send`: the station itself is not changed for the dashboard.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from visswarm_fly.dashboard.commands import CommandResult, DashboardCommand
from visswarm_fly.dashboard.snapshot import (
    AgentSnapshot,
    OutsiderSnapshot,
    Snapshot,
    StepSnapshot,
    obstacle_snapshots,
    step_statuses,
)

if TYPE_CHECKING:
    from visswarm_fly.dashboard.server import DashboardServer
    from visswarm_fly.fadar.messages import Status
    from visswarm_fly.ground.station import MissionStation

URL_FILE = "dashboard.url"
TOKEN_ENV = "VISSWARM_DASHBOARD_TOKEN"  # set by `demo --dashboard`, which prints the URL


def _action_name(action: object) -> str:
    return type(action).__name__.removesuffix("Action").lower()


def station_snapshot(station: MissionStation) -> Snapshot:
    """What the dashboard shows of `station` now."""
    now = time.monotonic()
    link = station.link
    statuses = station.view.statuses()
    agents = []
    for i in station.ids:
        status, pose = statuses.get(i), link.poses.latest(i)
        position = None
        if pose is not None:
            position = tuple(float(c) for c in pose.position)
        elif status is not None and status.position is not None:
            position = tuple(float(c) for c in status.position)
        agents.append(
            AgentSnapshot(
                id=i,
                state=status.state if status is not None else "?",
                flight_mode=status.flight_mode if status is not None else "",
                offboard=status is not None and status.flight_mode == "OFFBOARD",
                armed=status is not None and status.armed,
                in_air=status is not None and status.in_air,
                leader=status is not None and status.target is not None,
                fix=pose.fix_type if pose is not None else None,
                battery=status.battery if status is not None else None,
                position=position,  # type: ignore[arg-type]
                link_age=link.link_age(i, now),
                pose_age=now - pose.received if pose is not None else None,
                dropped=dict(status.dropped) if status is not None else {},
                last_error=status.last_error if status is not None else "",
                key_in_use_twice=i in station.record.compromised,
            )
        )
    steps = station.mission.steps
    marks = step_statuses(len(steps), station.interpreter.next_index)
    world = station.mission.world
    return Snapshot(
        mission=station.mission.name,
        phase=station.phase,
        t=station.mission_time(),
        paused=station.paused,
        radius=station.mission.swarm.radius,
        agents=tuple(agents),
        steps=tuple(
            StepSnapshot(s.index, s.name, _action_name(s.action), mark)
            for s, mark in zip(steps, marks, strict=True)
        ),
        events=tuple(station.events),
        ground_dropped=dict(link.poses.dropped + link.dropped),
        obstacles=obstacle_snapshots(world.obstacles) if world is not None else (),
        outsiders=_outsiders(station, statuses),
    )


def _outsiders(station: MissionStation, statuses: dict[int, Status | None]
               ) -> tuple[OutsiderSnapshot, ...]:
    """The outsiders the agents' fresh statuses report now, nearest first (a world only)."""
    if station.world is None:
        return ()
    from visswarm_fly.ground.world_record import outsiders_now

    return tuple(
        OutsiderSnapshot(o.id, o.position, o.radius, o.distance, o.agent)
        for o in outsiders_now(statuses, station.world.radii)
    )


def station_command(station: MissionStation) -> Callable[[DashboardCommand], CommandResult]:
    """The dashboard's command callable for `station`."""

    def command(request: DashboardCommand) -> CommandResult:
        who = "everyone" if request.everyone else f"agent {request.agents[0]}"
        station.say(f"dashboard: {request.action} for {who}")
        if request.everyone and request.action == "land":
            station.land_all()  # as on Ctrl-C: the steps stop, the station waits for landing
        elif request.everyone and request.action == "hold":
            station.hold_all()
        else:
            if request.everyone and request.action == "resume" and not station.landing:
                station.paused = False  # the steps go on where a hold for all paused them
            station.link.send_to(request.action, request.agents)
            if request.everyone and request.action == "abort":
                station.landing = station.paused = True  # the mission ends
        return CommandResult(True, f"{request.action} sent to {who}")

    return command


def parse_address(text: str) -> tuple[str, int]:
    """`[HOST:]PORT` as (host, port); the host is 127.0.0.1 (loopback) unless given."""
    from visswarm_fly.errors import InputError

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
        from visswarm_fly.errors import InputError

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
        from visswarm_fly.errors import InputError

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
    "station_command", "station_snapshot",
]
