"""`visswarm-fly view RUN_DIR [-o FILE.html]`: the run's self-contained 3-D replay page."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visswarm_fly.arguments import number
from visswarm_fly.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = (
        "A run directory is read as its writer wrote it: every CSV with its header, every "
        "value a plain number within 1e9 in size or nan; an infinite or larger value is refused "
        "with the file, the row and the column (exit 2)."
    )
    parser.add_argument(
        "run_dir", metavar="RUN_DIR", type=Path, help="a run directory (sim, demo or mission run)"
    )
    parser.add_argument(
        "--mission", type=Path, default=None, metavar="FILE",
        help="draw this mission's world (obstacles, outsiders) (default: RUN_DIR/mission.yaml "
        "when there is one; a simulator's run has none)",
    )
    parser.add_argument(
        "-o", "--out", type=Path, default=None, metavar="FILE.html",
        help="the page to write (default: RUN_DIR/replay.html)",
    )
    parser.add_argument(
        "--rate", type=number(above=0.0, maximum=1000.0, unit=" Hz"), default=10.0,
        help="frames per second of run time kept in the page (10)",
    )
    parser.add_argument(
        "--radius", type=number(above=0.0, maximum=100.0, unit=" m"), default=None,
        help="sphere radius, m (default: the summary's radius, else 0.5)",
    )


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.arguments import output_file

    out: Path = args.out if args.out is not None else args.run_dir / "replay.html"
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"{out}: -o: the page must be an .html file")
    output_file(out, "-o")
    from visswarm_fly.view.page import write_page
    from visswarm_fly.view.replay import load_replay, run_world

    world, warning = run_world(args.run_dir, args.mission)
    if warning is not None:
        print(f"visswarm-fly view: warning: {warning}", file=sys.stderr, flush=True)
    replay = load_replay(args.run_dir, args.rate, args.radius, world=world)
    size = write_page(replay, out)
    print(
        f"{out} ({size / 1e6:.1f} MB: {len(replay.ids)} agents, {replay.frames} frames at "
        f"{args.rate:g} Hz)"
    )
    return 0
