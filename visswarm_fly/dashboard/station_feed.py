"""The dashboard wired to a running `MissionStation`: a snapshot of it, commands into it.

Reads the station's public state (its link's latest poses and statuses, its steps and
sequencer, its phase and events) and calls what its own Ctrl-C handling calls (`land_all`,
`hold_all`) or its link's `send`: the station itself is not changed for the dashboard.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from visswarm_fly.dashboard.commands import CommandResult, DashboardCommand
from visswarm_fly.dashboard.snapshot import AgentSnapshot, Snapshot, StepSnapshot, step_statuses

if TYPE_CHECKING:
    from visswarm_fly.dashboard.server import DashboardServer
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
            )
        )
    steps = station.mission.steps
    marks = step_statuses(len(steps), station.interpreter.next_index)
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


def dashboard_url(address: str, token: str) -> str:
    """The page's URL for `address` ([HOST:]PORT) and `token`."""
    host, port = parse_address(address)
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/?token={token}"


async def open_dashboard(address: str, station: MissionStation) -> DashboardServer:
    """Start the dashboard of `station` on `address` ([HOST:]PORT); print its URL."""
    from visswarm_fly.dashboard.page import dashboard_page
    from visswarm_fly.dashboard.server import DashboardServer, new_token

    host, port = parse_address(address)
    token = os.environ.get(TOKEN_ENV) or new_token()
    server = DashboardServer(
        dashboard_page(), lambda: station_snapshot(station), station_command(station),
        station.ids, token,
    )  # fmt: skip
    try:
        url = await server.start(host, port)
    except OSError as error:  # in use, or not an address of this machine: before take-off
        from visswarm_fly.errors import InputError

        await server.close()
        raise InputError(
            f"--dashboard: {address}: cannot listen: {error.strerror or error}"
        ) from None
    print(f"dashboard: {url}", flush=True)
    # A terminal's live table redraws over that line: the URL is also in its events (the
    # screen only, not ground.log) and in <run dir>/dashboard.url (owner only, while it runs).
    station.events.append(f"dashboard: {url}")
    station.say(f"dashboard on http://{host}:{port}/ (URL with the token: dashboard.url)")
    path = station.options.out_dir / URL_FILE
    path.touch(mode=0o600)
    path.chmod(0o600)
    path.write_text(url + "\n", encoding="utf-8")
    server.on_close.append(lambda: path.unlink(missing_ok=True))
    return server


__all__ = [
    "TOKEN_ENV", "URL_FILE", "dashboard_url", "open_dashboard", "parse_address",
    "station_command", "station_snapshot",
]  # fmt: skip
