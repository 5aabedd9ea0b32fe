"""Reading a run directory back (for `plot` and the sim's safety warning), checked.

A CSV must have the header the writer writes (contracts.md) and that many numbers on
every row; summary.json must be a JSON object whose `steps_fired` entries have a numeric
`time`. Anything else is an InputError of one line naming the file and the line: a
corrupted run never draws a silently wrong picture.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.rundir.csv_rows import parse_rows

FloatArray = npt.NDArray[np.float64]


def read_table(path: Path, columns: tuple[str, ...]) -> FloatArray:
    """The rows of a run CSV as (rows, len(columns)) float64 ("nan" allowed, as written)."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise InputError(f"{path}: cannot read: {error.strerror or error}") from None
    header = data.split(b"\n", 1)[0].strip().decode("ascii", "replace")
    if header != ",".join(columns):
        raise InputError(
            f"{path}: line 1: header must be {','.join(columns)}, got {quoted(header)}"
        )
    table = parse_rows(data, len(columns))  # our own rows: plain decimals, ~8x faster
    if table is None:
        table = _slow_rows(path, data, len(columns))
    if not np.isfinite(table[:, 0]).all():
        raise InputError(f"{path}: t: every row needs a finite time")
    return table


def _slow_rows(path: Path, data: bytes, columns: int) -> FloatArray:
    rows: list[list[float]] = []
    for number, line in enumerate(data.decode("ascii", "replace").splitlines()[1:], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != columns:
            raise InputError(
                f"{path}: line {number}: {len(fields)} values, the header names {columns}"
            )
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            raise InputError(f"{path}: line {number}: not numbers: {quoted(line)}") from None
    return np.array(rows, dtype=np.float64).reshape(-1, columns)


def read_summary(run_dir: Path) -> dict[str, Any]:
    """summary.json of `run_dir` ({} when there is none), checked where plots use it."""
    path = run_dir / "summary.json"
    if not path.exists():
        return {}
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise InputError(f"{path}: not a readable JSON summary: {error}") from None
    if not isinstance(summary, dict):
        raise InputError(f"{path}: must be a JSON object, got {type(summary).__name__}")
    steps = summary.get("steps_fired", [])
    if not isinstance(steps, list):
        raise InputError(f"{path}: steps_fired: must be a list")
    for k, step in enumerate(steps):
        time = step.get("time") if isinstance(step, dict) else None
        if (
            not isinstance(time, int | float)
            or isinstance(time, bool)
            or not math.isfinite(time)
        ):
            raise InputError(f"{path}: steps_fired[{k}]: needs a numeric time, got {quoted(step)}")
    return summary


def closest_listed_pair(
    run_dir: Path, pairs: list[Any]
) -> tuple[tuple[int, int], float, float] | None:
    """Of the `close_pairs` of a summary, the pair that came closest: ((a, b), m, t s),
    from trajectory.csv (None when the file or the pairs cannot say)."""
    from visswarm_fly.rundir.writer import TRAJECTORY_COLUMNS

    wanted = [
        (int(p[0]), int(p[1]))
        for p in pairs
        if isinstance(p, list) and len(p) == 2 and all(isinstance(v, int) for v in p)
    ]
    if not wanted:
        return None
    try:
        rows = read_table(run_dir / "trajectory.csv", TRAJECTORY_COLUMNS)
    except InputError:
        return None
    best: tuple[tuple[int, int], float, float] | None = None
    by_id = {int(i): rows[rows[:, 1] == i] for i in {a for p in wanted for a in p}}
    for a, b in wanted:
        ra, rb = by_id.get(a), by_id.get(b)
        if ra is None or rb is None or not len(ra) or not len(rb):
            continue
        times, ia, ib = np.intersect1d(ra[:, 0], rb[:, 0], return_indices=True)
        if not len(times):
            continue
        d = np.linalg.norm(ra[ia, 2:5] - rb[ib, 2:5], axis=1)
        k = int(np.nanargmin(d)) if np.isfinite(d).any() else -1
        if k >= 0 and (best is None or d[k] < best[1]):
            best = ((a, b), float(d[k]), float(times[k]))
    return best


__all__ = ["closest_listed_pair", "read_summary", "read_table"]
