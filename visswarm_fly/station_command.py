"""`visswarm-fly mission ...`: the ground station (`ground`), and for `mission run
--dashboard` its live dashboard (`dashboard`): the one module that wires the two.

    visswarm-fly mission run MISSION [--out DIR] [zenoh options]
    visswarm-fly mission status                          [zenoh options]
    visswarm-fly mission target X Y Z [--agents 1,2]     [zenoh options]
    visswarm-fly mission release --agents 2,4            [zenoh options]
    visswarm-fly mission land [--agents 1,2]             [zenoh options]
    visswarm-fly mission abort [--agents 1,2]            [zenoh options]
    visswarm-fly mission resume [K]                      [zenoh options]

Zenoh options (all commands): --swarm NAME, --zenoh-listen EP, --zenoh-connect EP
(repeatable), --zenoh-config FILE (a Zenoh JSON5 file for routers/TLS; the endpoints
given are added to it). Multicast scouting stays off unless --zenoh-multicast.
Security (all commands): --keys DIR (node `ground`: TLS, access control, signed
commands and missions), or --insecure (a warning on every start); neither: exit 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from visswarm_fly.arguments import number, seconds, zenoh_endpoint
from visswarm_fly.errors import InputError

if TYPE_CHECKING:
    from visswarm_fly.fadar.session import ZenohSettings
    from visswarm_fly.ground.runner import OpenViewer, StationViewer
    from visswarm_fly.ground.station import MissionStation

ONE_SHOT = ("status", "target", "release", "land", "abort", "resume")
MAX_WAIT_S = 3600.0  # --wait of a one-shot command
MAX_COORDINATE_M = 1e6  # the mission files' bound on every number


def _zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("network")
    group.add_argument(
        "--swarm",
        default="visswarm",
        metavar="NAME",
        help="swarm name in the Zenoh keys (default: visswarm)",
    )
    group.add_argument(
        "--zenoh-listen",
        type=zenoh_endpoint,
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    group.add_argument(
        "--zenoh-connect",
        type=zenoh_endpoint,
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, e.g. tcp/10.0.0.11:7447 (repeatable)",
    )
    group.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="Zenoh JSON5 config file (routers, TLS); endpoints above are added",
    )
    group.add_argument(
        "--zenoh-multicast",
        action="store_true",
        help="allow Zenoh multicast scouting (off by default)",
    )
    from visswarm_fly.security.options import add_security_arguments

    add_security_arguments(parser.add_argument_group("security"))


def _agents(text: str) -> tuple[int, ...]:
    try:
        ids = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a list of ids such as 1,2,5") from None
    if not ids or not all(1 <= i <= 255 for i in ids):
        raise argparse.ArgumentTypeError(f"{text!r}: ids are 1..255")
    return ids


DASHBOARD_DEFAULT = "127.0.0.1:8080"  # `--dashboard` without a value


def dashboard_address(text: str) -> str:
    """An argparse type: `[HOST:]PORT` of the live dashboard, checked, as given."""
    from visswarm_fly.dashboard.serving import parse_address

    try:
        parse_address(text)
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--dashboard: ")) from None
    return text


def _dashboard_opener(args: argparse.Namespace) -> OpenViewer | None:
    """`--dashboard`: the live dashboard of the running station, else None."""
    if not args.dashboard:
        return None
    from visswarm_fly.dashboard.serving import DashboardBind, open_dashboard

    async def open_viewer(station: MissionStation) -> StationViewer:
        return await open_dashboard(args.dashboard, station, DashboardBind.of(args))

    return open_viewer


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="mission_command", metavar="ACTION", required=True)
    run_p = sub.add_parser("run", help="fly a mission with the agents on the network")
    run_p.add_argument("mission", metavar="MISSION", help="mission file (YAML)")
    run_p.add_argument(
        "--out", metavar="DIR", help="run directory (default: runs/<mission>-<time>)"
    )
    run_p.add_argument(
        "--force", action="store_true", help="overwrite the run already in --out DIR"
    )
    run_p.add_argument(
        "--ready-timeout",
        type=seconds(),
        default=60.0,
        metavar="S",
        help="seconds to wait for every agent to be ready (default 60)",
    )
    run_p.add_argument(
        "--dashboard",
        nargs="?",
        const=DASHBOARD_DEFAULT,
        type=dashboard_address,
        metavar="[HOST:]PORT",
        help="serve the live dashboard (default 127.0.0.1:8080; loopback unless HOST is "
        "given); its URL with this run's token is printed",
    )
    run_p.add_argument(
        "--dashboard-cert",
        metavar="PEM",
        help="serve the dashboard over TLS (https) with this certificate (chain); with"
        " --dashboard-key. Needed to listen beyond loopback",
    )
    run_p.add_argument("--dashboard-key", metavar="PEM", help="the --dashboard-cert's key")
    run_p.add_argument(
        "--dashboard-insecure-bind",
        action="store_true",
        help="let the dashboard listen beyond loopback on plain HTTP (its token readable by"
        " anyone on that network; a loud warning on every start)",
    )
    _zenoh_arguments(run_p)
    helps = {
        "status": "print every agent's status",
        "target": "give agents a target position (local ENU, m)",
        "release": "drop agents' targets: they become followers",
        "land": "land agents",
        "abort": "every agent holds, then lands",
        "resume": "take agents in failsafe or hold back into the swarm (each answers "
        "accepted, or refused with the reason when it is unsafe); exit 0 if all accepted",
    }
    for name in ONE_SHOT:
        p = sub.add_parser(name, help=helps[name], description=helps[name])
        if name == "target":
            # Three positionals, not one nargs=3 with a tuple metavar (argparse's help
            # formatter fails on that); run() joins them into args.position.
            coordinate = number(-MAX_COORDINATE_M, MAX_COORDINATE_M, unit=" m")
            height = number(0.0, MAX_COORDINATE_M, unit=" m (below the ground)")
            for axis in ("x", "y", "z"):
                p.add_argument(axis, type=height if axis == "z" else coordinate,
                               metavar=axis.upper(), help=f"{axis}, m")
            p.add_argument(
                "--mission", metavar="MISSION", default=None,
                help="the mission the swarm flies: a point outside its geofence, walls or "
                "altitude band is refused here, before anything is sent (each agent "
                "refuses such a point too, with the reason, and so does one below the ground)",
            )
        if name == "resume":
            p.add_argument(
                "agents",
                nargs="?",
                type=_agents,
                metavar="K",
                help="agent id (default: every agent)",
            )
        elif name != "status":
            p.add_argument(
                "--agents",
                type=_agents,
                required=name == "release",
                metavar="IDS",
                help="comma-separated ids (required)"
                if name == "release"
                else "comma-separated ids (default: every agent)",
            )
        p.add_argument(
            "--wait",
            type=seconds(MAX_WAIT_S),
            default=2.0,
            metavar="S",
            help="seconds to listen for status / acknowledgements (default 2)",
        )
        _zenoh_arguments(p)


def zenoh_settings(args: argparse.Namespace) -> ZenohSettings:
    from visswarm_fly.arguments import check_zenoh_config
    from visswarm_fly.fadar.keys import check_swarm
    from visswarm_fly.fadar.session import ZenohSettings

    try:
        check_swarm(args.swarm)
    except ValueError as error:
        raise InputError(f"--swarm: {error}") from None
    check_zenoh_config(args.zenoh_config)
    return ZenohSettings(
        listen=tuple(args.zenoh_listen),
        connect=tuple(args.zenoh_connect),
        config_file=args.zenoh_config,
        multicast_scouting=args.zenoh_multicast,
    )


def _check_point(args: argparse.Namespace) -> None:
    """`mission target --mission M`: refuse a point the addressed agents must not fly to."""
    from visswarm_fly.mission.bundled import resolve_mission
    from visswarm_fly.mission.loader import load_mission
    from visswarm_fly.mission.physical import point_problem

    mission = load_mission(resolve_mission(args.mission))
    agents = tuple(args.agents) if args.agents else mission.agent_ids
    unknown = [a for a in agents if a not in mission.agent_ids]
    if unknown:
        raise InputError(f"--agents: agent {unknown[0]} is not in {mission.source}")
    problem = point_problem(mission, args.position, agents)
    if problem:
        raise InputError(f"target refused: {problem} ({mission.source}); nothing sent")


def run(args: argparse.Namespace) -> int:
    import asyncio

    from visswarm_fly.security.options import secure_or_insecure

    settings = zenoh_settings(args)
    if args.mission_command == "target":
        args.position = (args.x, args.y, args.z)
        if args.mission is not None:
            _check_point(args)
    if args.mission_command == "run":
        import time
        from pathlib import Path

        from visswarm_fly.arguments import fresh_run_dir, output_dir
        from visswarm_fly.mission.briefing import mission_warnings
        from visswarm_fly.mission.loader import load_mission

        mission = load_mission(args.mission)  # a bad file fails here, before the network
        for line in mission_warnings(mission):  # what `visswarm-fly check` warns of
            print(f"visswarm-fly mission: warning: {line}", file=sys.stderr, flush=True)
        if not args.out:  # a safe name of the mission under runs/, never an existing run
            stamp = time.strftime("%Y%m%d-%H%M%S")
            args.out = str(fresh_run_dir(Path("runs"), mission.name, stamp))
        output_dir(args.out, "--out", force=args.force)
        from visswarm_fly.ground.runner import run_mission

        settings, codec = secure_or_insecure(args, "ground", args.swarm, settings)
        return asyncio.run(run_mission(args, settings, codec, _dashboard_opener(args)))
    from visswarm_fly.ground.one_shot import one_shot

    settings, codec = secure_or_insecure(args, "ground", args.swarm, settings)
    return asyncio.run(one_shot(args, settings, codec))
