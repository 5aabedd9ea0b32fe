"""`visswarm-fly agent`: the onboard agent of one vehicle.

    visswarm-fly agent --id K --connect URL [--swarm NAME] [--mission MISSION]
                       [--zenoh-listen EP] [--zenoh-connect EP]... [--zenoh-config FILE]
                       [--log-dir DIR] [--clock autopilot|host] (--keys DIR | --insecure)
                       [--max-radius M] [--max-altitude M] [--allow-no-geofence]

Without `--mission` the agent waits for the mission the ground station hands out.
`--keys DIR` (node `agent-<id>`): TLS, access control and signed messages; without keys
it runs only with `--insecure` (a warning on every start).
Hard limits, the agent's own (`mission.physical.HardLimits`): `--max-radius` m
horizontally from the mission origin (default 1000) and `--max-altitude` m above it
(default 120, the common regulatory ceiling). No mission and no command widens them: a
target, goto or take-off beyond them is refused, a mission reaching beyond them too, and
in the air beyond them the agent holds. With `--keys` a handed-out mission without a
geofence is refused, unless `--allow-no-geofence` (a warning on every start).
Exit status 2 with one line on stderr for a bad argument or file (a `--mission` beyond
the hard limits too), for neither `--keys` nor `--insecure`, and when another agent
already flies with the same id in the same swarm.
"""

from __future__ import annotations

import argparse

from visswarm_fly.arguments import mavsdk_url, number, seconds, whole, zenoh_endpoint
from visswarm_fly.errors import InputError
from visswarm_fly.mission.hard_limits import DEFAULT_MAX_ALTITUDE, DEFAULT_MAX_RADIUS
from visswarm_fly.security.options import add_security_arguments

NO_GEOFENCE_WARNING = (
    "WARNING: --allow-no-geofence: this agent takes a handed-out mission without a geofence;"
    " only its own hard limits (--max-radius, --max-altitude) bound where it flies"
)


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
    parser.add_argument(
        "--max-radius",
        type=number(above=0.0, unit=" m"),
        default=DEFAULT_MAX_RADIUS,
        metavar="M",
        help="hard limit: metres horizontally from the mission origin this agent never flies "
        f"beyond, whatever a mission or command says (default {DEFAULT_MAX_RADIUS:g})",
    )
    parser.add_argument(
        "--max-altitude",
        type=number(above=0.0, unit=" m"),
        default=DEFAULT_MAX_ALTITUDE,
        metavar="M",
        help="hard limit: metres above the mission origin this agent never flies beyond "
        f"(default {DEFAULT_MAX_ALTITUDE:g}, the common regulatory ceiling)",
    )
    parser.add_argument(
        "--allow-no-geofence",
        action="store_true",
        help="with --keys: take a handed-out mission without flight.geofence (refused "
        "otherwise); the hard limits alone bound it",
    )
    add_security_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.agent.stop_signals import stop_signals_blocked

    with stop_signals_blocked():  # before any thread starts: the agent's own thread takes them
        return _run(args)


def _choose_kernels() -> None:
    """The model's kernels as compiled ahead of time when `make` built them (no numba in the
    agent), else numba's JIT: `auto`, unless `VISSWARM_FLY_KERNELS` says otherwise. The mode
    is chosen when `visswarm_fly.jit.compiler` is first imported; where something imported
    it before (the agent run inside another program), it stays as chosen there."""
    import os
    import sys

    from visswarm_fly.jit import MODE_VARIABLE

    if "visswarm_fly.jit.compiler" in sys.modules:
        return
    chosen = MODE_VARIABLE not in os.environ
    if chosen:
        os.environ[MODE_VARIABLE] = "auto"
    try:
        import visswarm_fly.jit.compiler  # noqa: F401
    except (RuntimeError, ValueError) as error:  # `ahead` without a current build; a bad mode
        raise InputError(f"{MODE_VARIABLE}: {error}") from None
    finally:
        if chosen:  # the agent's choice, not its children's
            del os.environ[MODE_VARIABLE]


def _run(args: argparse.Namespace) -> int:
    import asyncio
    import sys

    _choose_kernels()
    from visswarm_fly.agent.agent import Agent
    from visswarm_fly.agent.options import AgentOptions
    from visswarm_fly.arguments import check_zenoh_config, output_dir
    from visswarm_fly.fadar.keys import check_swarm
    from visswarm_fly.fadar.session import ZenohSettings
    from visswarm_fly.mission.physical import HardLimits, mission_refusal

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
    limits = HardLimits(radius=args.max_radius, ceiling=args.max_altitude)
    if args.mission:
        from visswarm_fly.mission.loader import load_mission

        # A bad file, or one beyond the hard limits, fails here, before anything starts.
        refusal = mission_refusal(load_mission(args.mission), args.id, limits, False)
        if refusal:
            raise InputError(refusal)
    from visswarm_fly.security.options import secure_or_insecure

    zenoh, codec = secure_or_insecure(args, f"agent-{args.id}", args.swarm, zenoh)
    if args.allow_no_geofence and codec.secure:
        print(NO_GEOFENCE_WARNING, file=sys.stderr, flush=True)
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
        limits=limits,
        allow_no_geofence=args.allow_no_geofence,
    )
    return asyncio.run(Agent(options).run())
