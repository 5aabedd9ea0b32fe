"""`visswarm-fly demo [--agents N] [--out DIR]`: the whole system on one machine.

Starts the SITL fleet (`visswarm-fly sitl`), N onboard agents (`visswarm-fly agent`) and
the ground station (`visswarm-fly mission run`) flying `mission/demo.yaml`, all on
loopback with Zenoh in peer mode (`fadar.session.loopback_settings` layout), waits for the
ground station to finish, stops everything, and prints the run directory, the summary and
whether the flight was safe. Every process logs into `<run dir>/logs/`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from visswarm_fly.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--agents",
        type=int,
        default=5,
        metavar="N",
        help="number of vehicles and agents (default 5)",
    )
    parser.add_argument(
        "--out",
        type=Path,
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
        type=float,
        default=175.0,
        metavar="S",
        help="give up (land, stop everything) after S seconds (default 175)",
    )
    parser.add_argument(
        "--swarm", default="demo", metavar="NAME", help="swarm name on Zenoh (default demo)"
    )


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.demo.orchestra import run_demo
    from visswarm_fly.demo.scaled import default_demo_mission
    from visswarm_fly.mission.bundled import resolve_mission

    if not 1 <= args.agents <= 50:
        raise InputError(f"--agents: {args.agents} is not 1..50")
    if not args.timeout > 0:
        raise InputError("--timeout: must be positive")
    mission = resolve_mission(args.mission) if args.mission else default_demo_mission()
    if not mission.is_file():
        raise InputError(f"{mission}: --mission: no such file")
    return run_demo(mission, args.agents, args.out, args.timeout, args.swarm)
