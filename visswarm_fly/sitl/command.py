"""`visswarm-fly sitl`: N simulated PX4-like vehicles until Ctrl-C."""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from dataclasses import replace
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from visswarm_fly.arguments import port, whole
from visswarm_fly.errors import InputError

if TYPE_CHECKING:
    from visswarm_fly.sitl.fleet_config import FleetConfig

MAX_VEHICLES = 40  # = sitl.fleet.MAX_VEHICLES (the port layout; not imported: --help stays fast)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--count", type=whole(1, MAX_VEHICLES), default=None,
                        help=f"number of vehicles, 1..{MAX_VEHICLES} (default: the fleet "
                             "file's, else 1)")
    parser.add_argument("--base-port", type=whole(1024, 65535), default=None,
                        help="vehicle i sends to 127.0.0.1:BASE+i and listens on BASE+40+i "
                             "(default 14540)")
    parser.add_argument("--fleet", type=Path, default=None,
                        help="fleet description (YAML, see sitl/fleet.yaml); a parameter of PX4 "
                        "integer type (INT32, e.g. COM_OBL_RC_ACT) takes whole numbers only")
    parser.add_argument("--gcs-port", type=port, action="append", default=[],
                        help="also stream every vehicle to 127.0.0.1:PORT (QGroundControl: "
                             "14550); repeatable")
    parser.add_argument("--tlog-dir", type=str, default=None,
                        help="record each vehicle's traffic to DIR/vehicle<ID>.tlog")
    parser.add_argument("--bind", default="127.0.0.1",
                        help="address the vehicles listen on (default 127.0.0.1)")
    parser.add_argument("--mission", type=Path, default=None,
                        help="report the mission's world.traffic as ADSB_VEHICLE (its ENU "
                             "about the mission's origin) instead of the fleet file's traffic "
                             "list (its traffic_start and traffic_rate still apply)")
    parser.add_argument("--traffic-start", default=None, metavar="S|signal",
                        help="traffic time 0 (a path's t = 0) is S s after the stub starts "
                             "(default: the fleet file's traffic_start, else 0), or, with "
                             "`signal`, when the stub gets SIGUSR1 (a launcher sends it at the "
                             "mission's time 0, swarm on); no outsider is reported before")


def run(args: argparse.Namespace) -> int:
    import logging

    from visswarm_fly.arguments import output_dir
    from visswarm_fly.sitl.fleet import Fleet
    from visswarm_fly.sitl.fleet_config import FleetConfig, load_fleet_file

    config = load_fleet_file(args.fleet) if args.fleet is not None else FleetConfig()
    if args.count is not None:
        config = replace(config, count=args.count)
    if args.base_port is not None:
        config = replace(config, base_port=args.base_port)
    problem = config.layout_problem()
    if problem:
        raise InputError(f"--count/--base-port: {problem}")
    if args.tlog_dir is not None:
        output_dir(args.tlog_dir, "--tlog-dir", force=True)  # tlogs are per vehicle id
    outputs = config.outputs + tuple(("127.0.0.1", port) for port in args.gcs_port)
    tlogs = None if args.tlog_dir is None else Path(args.tlog_dir)
    config = _with_traffic(config, args.mission, args.traffic_start, args.fleet)
    config = replace(config, outputs=outputs, bind_host=args.bind, tlog_dir=tlogs)

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    fleet = Fleet(config)
    try:
        fleet.bind()
    except OSError as error:
        raise InputError(f"--base-port: cannot bind the vehicles' ports "
                         f"({config.listen_port(0)}..{config.listen_port(config.count - 1)}): "
                         f"{error.strerror or error}") from error

    def on_signal(signum: int, frame: FrameType | None) -> None:
        fleet.request_stop()

    def on_traffic_start(signum: int, frame: FrameType | None) -> None:
        # Not under the fleet's lock here: the loop may hold it in this very thread.
        threading.Thread(target=fleet.start_traffic, name="traffic-start", daemon=True).start()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGUSR1, on_traffic_start)
    print(f"sitl: {config.count} vehicle(s); vehicle i: sysid i+1, sends to "
          f"127.0.0.1:{config.base_port}+i, listens on {config.bind_host}:"
          f"{config.listen_port(0)}+i. Ctrl-C stops.", file=sys.stderr, flush=True)
    if config.traffic is not None and config.traffic.traffic:
        t = config.traffic
        when = "at SIGUSR1" if t.start is None else f"{t.start:g} s after start"
        print(f"sitl: {len(t.traffic)} outsider(s) reported as ADSB_VEHICLE at {t.rate_hz:g} Hz "
              f"each; traffic time 0 is {when}", file=sys.stderr, flush=True)
    try:
        fleet.run()
    finally:
        dropped = sum(v.stats["dropped"] for v in fleet.vehicles)
        fleet.stop()
        print(f"sitl: stopped {config.count} vehicle(s) cleanly ({dropped} bad or unexpected "
              "inputs dropped)", file=sys.stderr)
    return 0


def _traffic_start(text: str) -> float | None:
    """`--traffic-start`: s (0 to 1e6) or `signal` (None: at SIGUSR1)."""
    if text == "signal":
        return None
    try:
        start = float(text)
    except ValueError:
        start = math.nan
    if not 0.0 <= start < 1e6:
        raise InputError(f"--traffic-start: must be 0 to 1e6 s or `signal`, got {text!r}")
    return start


def _with_traffic(
    config: FleetConfig, mission: Path | None, start: str | None, fleet: Path | None = None
) -> FleetConfig:
    """The fleet's traffic from `--mission` (its world's, about its origin) and with
    `--traffic-start`; InputError if an outsider has a vehicle's system id."""
    from visswarm_fly.sitl.geodesy import GeoPoint
    from visswarm_fly.sitl.traffic import TrafficScript, script_of

    script = config.traffic
    if mission is not None:
        from visswarm_fly.mission.loader import load_mission

        loaded = load_mission(mission)
        o = loaded.origin
        traffic = loaded.world.traffic if loaded.world is not None else ()
        base = config.traffic or TrafficScript()  # the fleet file's start and rate stay
        script = script_of(traffic, str(mission), GeoPoint(o.lat, o.lon, o.alt), base.start,
                           base.rate_hz)
    if start is not None:
        script = replace(script or TrafficScript(), start=_traffic_start(start))
    if script is None:
        return config
    for outsider in script.traffic:
        if outsider.id <= config.count:
            raise InputError(f"{mission or fleet}: traffic: outsider id {outsider.id} is a "
                             f"vehicle's system id (1 to {config.count})")
    return replace(config, traffic=script)
