"""`python -m visswarm_fly.sitl ...`: the `visswarm-fly sitl` subcommand on its own."""

from __future__ import annotations

import argparse
import sys

from visswarm_fly.errors import InputError
from visswarm_fly.sitl import command


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="visswarm-fly sitl",
                                     description="simulated PX4-like vehicles until Ctrl-C")
    command.add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return command.run(args)
    except InputError as error:
        print(f"visswarm-fly sitl: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
