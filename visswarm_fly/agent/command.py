"""`visswarm-fly agent`: the onboard agent of one vehicle.

    visswarm-fly agent --id K --connect URL [--swarm NAME] [--mission MISSION]
                       [--zenoh-listen EP] [--zenoh-connect EP]... [--zenoh-config FILE]
                       [--log-dir DIR] [--clock autopilot|host] (--keys DIR | --insecure)

Without `--mission` the agent waits for the mission the ground station hands out.
`--keys DIR` (node `agent-<id>`): TLS, access control and signed messages; without keys
it runs only with `--insecure` (a warning on every start).
Exit status 2 with one line on stderr for a bad argument or file, for neither `--keys`
nor `--insecure`, and when another agent already flies with the same id in the same swarm.
"""

from __future__ import annotations

import argparse

from visswarm_fly.arguments import mavsdk_url, seconds, whole, zenoh_endpoint
from visswarm_fly.errors import InputError
from visswarm_fly.security.options import add_security_arguments


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--id",
        type=whole(1, 255),
        required=True,
        metavar="K",
        help="the vehicle's id (its MAVLink system id, 1..255)",
    )
    parser.add_argument(
        "--connect",
        type=mavsdk_url,
        required=True,
        metavar="URL",
        help="MAVSDK connection URL of the autopilot, e.g. udpin://0.0.0.0:14540",
    )
    parser.add_argument(
        "--swarm",
        default="visswarm",
        metavar="NAME",
        help="swarm name in the Zenoh keys (default: visswarm)",
    )
    parser.add_argument(
        "--mission",
        metavar="MISSION",
        help="mission file with the controller settings; default: wait for the "
        "ground station's hand-out",
    )
    parser.add_argument(
        "--zenoh-listen",
        type=zenoh_endpoint,
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7448 (repeatable)",
    )
    parser.add_argument(
        "--zenoh-connect",
        type=zenoh_endpoint,
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to (repeatable)",
    )
    parser.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="Zenoh JSON5 config file (routers, TLS); the endpoints above are added",
    )
    parser.add_argument(
        "--log-dir", metavar="DIR", help="write this run's structured JSON log into DIR"
    )
    parser.add_argument(
        "--connect-timeout",
        type=seconds(3600.0),
        default=30.0,
        metavar="S",
        help="seconds to wait for the autopilot and its health (default 30)",
    )
    parser.add_argument(
        "--clock",
        choices=("autopilot", "host"),
        default="autopilot",
        help="the swarm's clock (pose stamps and ages): the autopilot's GNSS time from "
        "MAVLink SYSTEM_TIME (default), or this host's clock when it is NTP/PTP-synchronised",
    )
    add_security_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.agent.stop_signals import stop_signals_blocked

    with stop_signals_blocked():  # before any thread starts: the agent's own thread takes them
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    import asyncio

    from visswarm_fly.agent.agent import Agent, AgentOptions
    from visswarm_fly.arguments import check_zenoh_config, output_dir
    from visswarm_fly.fadar.keys import check_swarm
    from visswarm_fly.fadar.session import ZenohSettings

    try:
        check_swarm(args.swarm)
    except ValueError as error:
        raise InputError(f"--swarm: {error}") from None
    check_zenoh_config(args.zenoh_config)
    if args.log_dir is not None:
        output_dir(args.log_dir, "--log-dir", force=True)  # logs are added, never replaced
    zenoh = ZenohSettings(
        listen=tuple(args.zenoh_listen),
        connect=tuple(args.zenoh_connect),
        config_file=args.zenoh_config,
    )
    if args.mission:
        from visswarm_fly.mission.loader import load_mission

        load_mission(args.mission)  # a bad file fails here, before anything starts
    from visswarm_fly.security.options import secure_or_insecure

    zenoh, codec = secure_or_insecure(args, f"agent-{args.id}", args.swarm, zenoh)
    options = AgentOptions(
        agent_id=args.id,
        connect=args.connect,
        swarm=args.swarm,
        mission_path=args.mission,
        zenoh=zenoh,
        log_dir=args.log_dir,
        connect_timeout=args.connect_timeout,
        clock=args.clock,
        codec=codec,
    )
    return asyncio.run(Agent(options).run())
