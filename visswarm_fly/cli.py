"""The `visswarm-fly` command line: one console script, one module per subcommand.

Each subcommand module exposes `add_arguments(parser)` and `run(args) -> int` and keeps
its heavy imports (numba, MAVSDK, Zenoh, matplotlib) inside `run`, so `--help` is instant.
"""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import importlib
import signal
import sys
from collections.abc import Sequence

from visswarm_fly import __version__
from visswarm_fly.arguments import OneLineParser
from visswarm_fly.errors import InputError, one_line

# name -> (module, one-line help); order is the order of `visswarm-fly --help`.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("visswarm_fly.demo.command", "the whole system on one machine"),
    "check": ("visswarm_fly.mission.check_command", "what a mission will do, before it flies"),
    "sim": ("visswarm_fly.sim.command", "the fast multi-agent simulator"),
    "rehearse": (
        "visswarm_fly.rehearsal.command",
        "a mission through the whole flight stack on virtual time, with faults",
    ),
    "sweep": ("visswarm_fly.sweep.command", "mission settings × seeds, run in parallel"),
    "sitl": ("visswarm_fly.sitl.command", "simulated PX4-like vehicles until Ctrl-C"),
    "agent": ("visswarm_fly.agent.command", "the onboard agent of one vehicle"),
    "mission": ("visswarm_fly.station_command", "the ground station"),
    "keys": ("visswarm_fly.security.command", "the swarm's keys, revocation and Zenoh configs"),
    "plot": ("visswarm_fly.rundir.command", "the metric plots of a run directory"),
    "compare": (
        "visswarm_fly.rundir.compare_command",
        "several run directories overlaid on one time axis; a table of their differences",
    ),
    "view": ("visswarm_fly.view.command", "a self-contained 3-D replay page of a run"),
    "animate": ("visswarm_fly.view.animate_command", "an animation (GIF or MP4) of a run"),
    "observe": ("visswarm_fly.observe", "draw one observation image to PNG"),
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole command line; with `only`, the arguments of that subcommand alone (the
    others are listed for `--help` but their modules, and what they import, stay unloaded:
    `sim` does not pay for MAVSDK, Zenoh or the SITL's kernels). `only=""`: none."""
    parser = OneLineParser(
        prog="visswarm-fly",
        description="Vision-based multirotor swarming: simulator, onboard agent, ground station.",
    )
    parser.add_argument("--version", action="version", version=f"visswarm-fly {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        command_parser = sub.add_parser(name, help=help_text, description=help_text)
        if only is not None and name != only:
            continue
        module = importlib.import_module(module_name)
        module.add_arguments(command_parser)
        command_parser.set_defaults(_run=module.run)
    return parser


def _user_error(error: BaseException) -> str | None:
    """The one line for an error a user's input caused, or None for a bug (traceback)."""
    if isinstance(error, InputError):
        return str(error)
    if isinstance(error, OSError):  # a last resort: the commands check their paths first
        where = error.filename if error.filename is not None else "(system)"
        return f"{where}: {error.strerror or error}"
    if type(error).__name__ == "ZError":  # zenoh's one error type: a bad endpoint or config
        from visswarm_fly.arguments import zenoh_problem

        return f"zenoh: {zenoh_problem(error)}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand; argparse errors exit 2 (SystemExit) with one line on stderr,
    bad input found later returns 2 with one line, Ctrl-C returns 130."""
    words = list(sys.argv[1:] if argv is None else argv)
    # The subcommand is the first word that is not an option (the top level has only
    # --help and --version); anything else is argparse's to refuse.
    named = next((w for w in words if not w.startswith("-")), "")
    parser = build_parser(named if named in COMMANDS else "")
    args = parser.parse_args(words)
    # `kill -USR2 <pid>` writes every thread's Python stack to stderr (the process goes on):
    # how a hung part is looked into, and what ProcessGroup sends before a SIGKILL. It is
    # faulthandler's C handler, so it answers even while a thread holds the interpreter.
    # (Not where stderr is no file: a caller that captures it, as the tests' in-process runs.)
    with contextlib.suppress(ValueError, OSError, AttributeError):
        faulthandler.register(signal.SIGUSR2, file=sys.stderr, all_threads=True)
    try:
        return int(args._run(args))
    except KeyboardInterrupt:
        return 130
    except Exception as error:
        line = _user_error(error)
        if line is None:
            raise
        print(one_line(f"visswarm-fly {args.command}: {line}"), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
