"""A running `MissionStation` as the live dashboard sees it: a typed snapshot of it now
(`station_snapshot`), and the operator's requests carried out on it (`station_command`).

Reads the station's public state (its link's latest poses and statuses, its steps and
sequencer, its phase and events) and calls what its own Ctrl-C handling calls (`land_all`,
`hold_all`) or its link's `send_to`: the station itself is not changed for the dashboard.
Positions ENU about the mission origin (m); ages in s.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from visswarm_fly.fadar.messages import Status
from visswarm_fly.ground.operator_requests import CommandResult, DashboardCommand
from visswarm_fly.ground.snapshot import (
    AgentSnapshot,
    OutsiderSnapshot,
    Snapshot,
    StepSnapshot,
    obstacle_snapshots,
    step_statuses,
)
from visswarm_fly.ground.station import MissionStation
from visswarm_fly.ground.world_record import outsiders_now
from visswarm_fly.orders import order_of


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
            station.link.send_to(order_of(request.action), request.agents)
            if request.everyone and request.action == "abort":
                station.landing = station.paused = True  # the mission ends
        return CommandResult(True, f"{request.action} sent to {who}")

    return command


__all__ = ["station_command", "station_snapshot"]
