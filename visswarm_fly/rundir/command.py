"""`visswarm-fly plot RUN_DIR`: redraw metrics.png and trajectory.png from a run's CSVs."""

from __future__ import annotations

import argparse
from pathlib import Path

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


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.arguments import output_file

    run_dir: Path = args.run_dir
    for name in ("metrics.csv", "trajectory.csv"):
        if not (run_dir / name).is_file():
            raise InputError(f"{run_dir}: {name}: missing (not a run directory?)")
    for name in ("metrics.png", "trajectory.png"):
        output_file(run_dir / name, "output")
    from visswarm_fly.rundir.plots import redraw

    metrics_png, trajectory_png = redraw(run_dir)  # InputError for a corrupted CSV/summary
    print(f"{metrics_png}\n{trajectory_png}")
    return 0
