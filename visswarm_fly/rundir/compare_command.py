"""`visswarm-fly compare RUN_A RUN_B [...] [-o FILE]`: several runs overlaid on one time
axis, and a table of their differences (the shell around `rundir.compare`).

Reads each run directory (summary.json, metrics.csv, trajectory.csv, checked by
`rundir.reading`), prints the table to stdout and writes the overlay picture
(`compare_plot`), `compare.png` in the current directory unless `-o` says otherwise.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.json_value import JsonObject
from visswarm_fly.rundir.compare import MOVING_SPEED, FiredStep, Run
from visswarm_fly.rundir.fired_steps import fired_steps, step_time

RUN_FILES = ("summary.json", "metrics.csv", "trajectory.csv")


def step_name(text: str) -> str:
    """An argparse type: a step's index or name (not empty)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("needs a step index or name, got nothing")
    return text


step_name.__name__ = "step"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = (
        "A run directory is read as its writer wrote it: every CSV with its header, every "
        "value a plain number within 1e9 in size or nan; an infinite or larger value is refused "
        "with the file, the row and the column (exit 2)."
    )
    from visswarm_fly.arguments import number

    parser.add_argument(
        "runs", metavar="RUN_DIR", type=Path, nargs="+",
        help="two or more run directories (sim, demo or mission run); the first is the "
        "reference the differences are taken to",
    )
    parser.add_argument(
        "--align", metavar="STEP", type=step_name, default=None,
        help="the mission step (index or name) every run's clock is set to 0 at "
        "(default: the first step of the first run that is not a takeoff)",
    )
    parser.add_argument(
        "-o", "--out", metavar="FILE", type=Path, default=Path("compare.png"),
        help="the picture to write (default compare.png)",
    )
    parser.add_argument(
        "--moving-speed", metavar="M/S", type=number(0.0, 100.0, unit=" m/s"),
        default=MOVING_SPEED,
        help="swarm speed above which the polarization counts as 'while moving' "
        f"(default {MOVING_SPEED:g})",
    )


def _steps(path: Path, summary: JsonObject) -> tuple[FiredStep, ...]:
    """summary.json's `steps_fired` (times already checked by read_summary)."""
    steps: list[FiredStep] = []
    for k, entry in enumerate(fired_steps(summary)):
        index, name, action = entry.get("index"), entry.get("name", ""), entry.get("action")
        if not isinstance(index, int) or isinstance(index, bool) or index < 0:
            raise InputError(
                f"{path}: steps_fired[{k}]: index: must be a whole number, got {quoted(index)}"
            )
        if not isinstance(name, str) or not (action is None or isinstance(action, str)):
            raise InputError(f"{path}: steps_fired[{k}]: name and action must be text")
        steps.append(FiredStep(index, step_time(entry), name, action))
    return tuple(steps)


def _kind(summary: JsonObject) -> str:
    """"flight" (the ground station says so), "sim" (the simulator's summary has its
    `sim_time`), else "run"."""
    source = summary.get("source")
    if source in ("sim", "flight"):
        return str(source)
    return "sim" if "sim_time" in summary else "run"


def last_positions(trajectory: np.ndarray) -> np.ndarray:
    """(agents, 3): each agent's position in its last trajectory.csv row (latest time)."""
    if not trajectory.shape[0]:
        return np.zeros((0, 3))
    order = np.lexsort((trajectory[:, 0], trajectory[:, 1]))  # by id, then time
    rows = trajectory[order]
    last = np.flatnonzero(np.r_[rows[1:, 1] != rows[:-1, 1], True])
    return np.asarray(rows[last, 2:5], dtype=np.float64)


def load_run(path: Path, name: str) -> Run:
    """One run directory as a `Run`; InputError of one line when it is not one."""
    from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS
    from visswarm_fly.rundir.reading import read_summary, read_table

    if not path.exists():
        raise InputError(f"{path}: RUN_DIR: no such directory")
    if not path.is_dir():
        raise InputError(f"{path}: RUN_DIR: not a directory")
    for file in RUN_FILES:
        if not (path / file).is_file():
            raise InputError(f"{path}: {file}: missing (not a run directory?)")
    summary = read_summary(path)
    metrics = read_table(path / "metrics.csv", METRICS_COLUMNS)
    if not metrics.shape[0]:
        raise InputError(f"{path / 'metrics.csv'}: rows: none (an empty run)")
    trajectory = read_table(path / "trajectory.csv", TRAJECTORY_COLUMNS)
    times = np.concatenate([metrics[:, 0], trajectory[:, 0]])
    return Run(
        path=str(path),
        name=name,
        kind=_kind(summary),
        mission=str(summary.get("mission", "")),
        steps=_steps(path / "summary.json", summary),
        metrics=metrics,
        final_positions=last_positions(trajectory),
        start=float(times.min()),
        end=float(times.max()),
    )


def run_names(paths: list[Path]) -> list[str]:
    """Each run's name: its directory's name, or the path as given when two share one."""
    names = [p.resolve().name or str(p) for p in paths]
    return [str(p) if names.count(n) > 1 else n for p, n in zip(paths, names, strict=True)]


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.arguments import output_file

    paths: list[Path] = args.runs
    if len(paths) < 2:
        raise InputError(f"{paths[0]}: RUN_DIR: compare needs at least two run directories")
    out = output_file(args.out, "-o")
    runs = [load_run(p, n) for p, n in zip(paths, run_names(paths), strict=True)]
    from visswarm_fly.rundir.compare import compare, table

    comparison = compare(runs, args.align, args.moving_speed)
    from visswarm_fly.rundir.compare_plot import draw

    draw(comparison, out)
    print(table(comparison))
    print(f"\n{out}")
    return 0
