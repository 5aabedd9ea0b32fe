"""`visswarm-fly demo [--agents N] [--out DIR]`: the whole system on one machine.

Starts the SITL fleet (`visswarm-fly sitl`), N onboard agents (`visswarm-fly agent`) and
the ground station (`visswarm-fly mission run`) flying `mission/demo.yaml`, all on
loopback with Zenoh in peer mode (`fadar.session.loopback_settings` layout) on TLS with
access control and signed messages (keys made fresh in `<run dir>/keys/`; `--insecure`:
none of that, loudly), waits for the ground station to finish, stops everything, and
prints the run directory, the summary and whether the flight was safe. Every process
logs into `<run dir>/logs/`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from visswarm_fly.arguments import seconds, whole
from visswarm_fly.errors import InputError

MAX_AGENTS = 40  # = sitl.fleet.MAX_VEHICLES: one SITL fleet's port layout


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--agents",
        type=whole(1, MAX_AGENTS),
        default=5,
        metavar="N",
        help=f"number of vehicles and agents, 1..{MAX_AGENTS} (default 5)",
    )
    parser.add_argument(
        "--out",
        type=str,
        default=None,
        metavar="DIR",
        help="run directory (default runs/demo-<time>)",
    )
    parser.add_argument(
        "--mission",
        type=Path,
        default=None,
        metavar="MISSION",
        help="mission file (or bundled mission name) to fly instead of mission/demo.yaml",
    )
    parser.add_argument(
        "--timeout",
        type=seconds(),
        default=175.0,
        metavar="S",
        help="give up (land, stop everything) after S seconds (default 175)",
    )
    parser.add_argument(
        "--swarm", default="demo", metavar="NAME", help="swarm name on Zenoh (default demo)"
    )
    parser.add_argument(
        "--insecure",
        action="store_true",
        help="run every node WITHOUT keys: no TLS, access control or signatures (default:"
        " fresh keys in <run dir>/keys/, every node secured)",
    )
    from visswarm_fly.station_command import DASHBOARD_DEFAULT, dashboard_address

    parser.add_argument(
        "--dashboard",
        nargs="?",
        const=DASHBOARD_DEFAULT,
        type=dashboard_address,
        metavar="[HOST:]PORT",
        help=f"serve the ground station's live dashboard (default {DASHBOARD_DEFAULT}); its "
        "URL with this run's token is printed",
    )


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.arguments import output_dir
    from visswarm_fly.demo.orchestra import run_demo
    from visswarm_fly.demo.scaled import default_demo_mission
    from visswarm_fly.fadar.keys import check_swarm
    from visswarm_fly.mission.bundled import resolve_mission
    from visswarm_fly.mission.loader import load_mission

    try:
        check_swarm(args.swarm)
    except ValueError as error:
        raise InputError(f"--swarm: {error}") from None
    if args.dashboard:
        from visswarm_fly.dashboard.server import is_loopback
        from visswarm_fly.dashboard.serving import parse_address

        if not is_loopback(parse_address(args.dashboard)[0]):
            raise InputError(
                f"--dashboard: {args.dashboard}: the demo serves its dashboard on loopback only"
                " (`mission run --dashboard-cert/--dashboard-key` serves one beyond, over TLS)"
            )
    mission = resolve_mission(args.mission) if args.mission else default_demo_mission()
    if not mission.is_file():
        raise InputError(f"{mission}: --mission: no such file")
    load_mission(mission)  # a bad file fails here, before any process starts
    if args.out is not None:
        output_dir(args.out, "--out")
    out = None if args.out is None else Path(args.out)
    return run_demo(
        mission, args.agents, out, args.timeout, args.swarm, args.insecure, args.dashboard
    )
