"""The `visswarm-fly` command line: one console script, one module per subcommand.

Each subcommand module exposes `add_arguments(parser)` and `run(args) -> int` and keeps
its heavy imports (numba, MAVSDK, Zenoh, matplotlib) inside `run`, so `--help` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from visswarm_fly import __version__
from visswarm_fly.errors import InputError

# name -> (module, one-line help); order is the order of `visswarm-fly --help`.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("visswarm_fly.demo.command", "the whole system on one machine"),
    "sim": ("visswarm_fly.sim.command", "the fast multi-agent simulator"),
    "sitl": ("visswarm_fly.sitl.command", "simulated PX4-like vehicles until Ctrl-C"),
    "agent": ("visswarm_fly.agent.command", "the onboard agent of one vehicle"),
    "mission": ("visswarm_fly.ground.command", "the ground station"),
    "keys": ("visswarm_fly.security.command", "the swarm's keys, revocation and Zenoh configs"),
    "plot": ("visswarm_fly.rundir.command", "the metric plots of a run directory"),
    "observe": ("visswarm_fly.observe", "draw one observation image to PNG"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="visswarm-fly",
        description="Vision-based multirotor swarming: simulator, onboard agent, ground station.",
    )
    parser.add_argument("--version", action="version", version=f"visswarm-fly {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(module_name)
        command_parser = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(command_parser)
        command_parser.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args))
    except InputError as error:
        print(f"visswarm-fly {args.command}: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
