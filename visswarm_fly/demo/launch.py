"""`python -m visswarm_fly.demo.launch COMMAND ARGS...`: one `visswarm-fly` subcommand.

The demo starts its children through this instead of the whole CLI so that each child
imports only its own subcommand (`cli.COMMANDS` names the module): a child starts faster
and does not depend on every other subcommand importing cleanly. Same arguments, same
exit statuses as `visswarm-fly COMMAND ...`.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from visswarm_fly.cli import COMMANDS
from visswarm_fly.errors import InputError


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in COMMANDS:
        print(f"launch: first argument must be one of {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    name, rest = argv[0], argv[1:]
    module = importlib.import_module(COMMANDS[name][0])
    parser = argparse.ArgumentParser(prog=f"visswarm-fly {name}")
    module.add_arguments(parser)
    args = parser.parse_args(rest)
    args.command = name
    try:
        return int(module.run(args))
    except InputError as error:
        print(f"visswarm-fly {name}: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
