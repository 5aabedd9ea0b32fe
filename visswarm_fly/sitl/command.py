"""`visswarm-fly sitl`: N simulated PX4-like vehicles until Ctrl-C."""

from __future__ import annotations

import argparse
import signal
import sys
from dataclasses import replace
from pathlib import Path
from types import FrameType

from visswarm_fly.arguments import port, whole
from visswarm_fly.errors import InputError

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


def run(args: argparse.Namespace) -> int:
    import logging

    from visswarm_fly.arguments import output_dir
    from visswarm_fly.sitl.fleet import Fleet, FleetConfig, load_fleet_file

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

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(f"sitl: {config.count} vehicle(s); vehicle i: sysid i+1, sends to "
          f"127.0.0.1:{config.base_port}+i, listens on {config.bind_host}:"
          f"{config.listen_port(0)}+i. Ctrl-C stops.", file=sys.stderr, flush=True)
    try:
        fleet.run()
    finally:
        dropped = sum(v.stats["dropped"] for v in fleet.vehicles)
        fleet.stop()
        print(f"sitl: stopped {config.count} vehicle(s) cleanly ({dropped} bad or unexpected "
              "inputs dropped)", file=sys.stderr)
    return 0
