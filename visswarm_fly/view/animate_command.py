"""`visswarm-fly animate RUN_DIR -o FILE.gif|FILE.mp4`: an animation of a run."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visswarm_fly.arguments import number, whole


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
        "-o", "--out", type=Path, required=True, metavar="FILE.gif|FILE.mp4",
        help="the animation: .gif (Pillow) or .mp4 (needs the video extra: imageio-ffmpeg)",
    )
    parser.add_argument(
        "--fps", type=whole(1, 60), default=10,
        help="frames per second of video (10)",
    )
    parser.add_argument(
        "--speed", type=number(above=0.0, maximum=1000.0), default=4.0,
        help="seconds of run time per second of video (4)",
    )


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.arguments import output_file
    from visswarm_fly.view.animation import animate_run, check_output

    out: Path = args.out
    check_output(out)
    output_file(out, "-o")
    terminal = sys.stdout.isatty()

    def progress(done: int, total: int) -> None:
        if terminal and (done == total or done % 10 == 0):
            print(f"\rframe {done}/{total}", end="\n" if done == total else "", flush=True)

    from visswarm_fly.view.replay import run_world

    world, warning = run_world(args.run_dir, args.mission)
    if warning is not None:
        print(f"visswarm-fly animate: warning: {warning}", file=sys.stderr, flush=True)
    frames = animate_run(args.run_dir, out, args.fps, args.speed, progress, world=world)
    print(f"{out} ({frames} frames at {args.fps:g} fps, {out.stat().st_size / 1e6:.1f} MB)")
    return 0
