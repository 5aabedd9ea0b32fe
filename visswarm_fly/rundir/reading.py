"""Reading a run directory back (for `plot` and the sim's safety warning), checked.

A CSV must have the header the writer writes (docs/simulator.md, "The run directory") and
that many numbers on every row; summary.json must be a JSON object whose `steps_fired`
entries have a numeric `time`. Anything else is an InputError of one line naming the file
and the line: a corrupted run never draws a silently wrong picture.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.json_value import JsonObject
from visswarm_fly.rundir.csv_rows import parse_rows
from visswarm_fly.rundir.layout import TRAJECTORY_COLUMNS

FloatArray = npt.NDArray[np.float64]


def read_table(path: Path, columns: tuple[str, ...]) -> FloatArray:
    """The rows of a run CSV as (rows, len(columns)) float64 ("nan" allowed, as written).

    A header of `columns` followed by more (a world's metrics.csv: `WORLD_METRICS_COLUMNS`)
    is read whole and the table cut to `columns`."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise InputError(f"{path}: cannot read: {error.strerror or error}") from None
    header = data.split(b"\n", 1)[0].strip().decode("ascii", "replace")
    named = header.split(",")
    if named[: len(columns)] != list(columns) or "" in named:
        raise InputError(
            f"{path}: line 1: header must be {','.join(columns)}, got {quoted(header)}"
        )
    table = parse_rows(data, len(named))  # our own rows: plain decimals, ~8x faster
    if table is None:
        table = _slow_rows(path, data, len(named))
    if not np.isfinite(table[:, 0]).all():
        raise InputError(f"{path}: t: every row needs a finite time")
    _check_magnitudes(path, table, tuple(named))
    return np.ascontiguousarray(table[:, : len(columns)]) if len(named) > len(columns) else table


MAX_VALUE = 1e9  # |value| in a run CSV: far beyond any field (m, m/s, s), drawable by plots


def _check_magnitudes(path: Path, table: FloatArray, columns: tuple[str, ...]) -> None:
    """Every value is "nan" (not known) or finite within MAX_VALUE: a row with an infinite
    or absurd value names its row, column and value (a plot could not draw it)."""
    with np.errstate(invalid="ignore"):
        bad = np.abs(table) > MAX_VALUE  # inf too; nan compares False
    if not bad.any():
        return
    row, column = (int(k) for k in np.argwhere(bad)[0])
    value = float(table[row, column])
    raise InputError(
        f"{path}: row {row + 1}: {columns[column]} = {value:g}: not a value a run writes "
        f"(|value| <= {MAX_VALUE:g}, or nan)"
    )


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


def read_summary(run_dir: Path) -> JsonObject:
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


MAX_SCAN_ROWS = 5_000_000  # trajectory rows `closest_pair` reads (~200 MB); beyond: None


def closest_pair(run_dir: Path, within: float) -> tuple[tuple[int, int], float, float] | None:
    """The two agents that came closest in trajectory.csv, if closer than `within` (m):
    ((a, b) ids, distance m, time s); None when no pair did, or the file is missing,
    corrupted or longer than MAX_SCAN_ROWS rows. One k-d tree per recorded instant."""
    from scipy.spatial import cKDTree

    path = run_dir / "trajectory.csv"
    try:
        if path.stat().st_size > MAX_SCAN_ROWS * 40:  # a row is ~40-60 bytes
            return None
        rows = read_table(path, TRAJECTORY_COLUMNS)
    except (OSError, InputError):
        return None
    best: tuple[tuple[int, int], float, float] | None = None
    order = np.argsort(rows[:, 0], kind="stable")  # rows of one instant together
    times = np.unique(rows[:, 0])
    bounds = [*np.searchsorted(rows[order, 0], times), len(rows)]
    for k, t in enumerate(times):
        frame = rows[order[bounds[k] : bounds[k + 1]]]
        positions = frame[:, 2:5]
        if len(frame) < 2 or not np.isfinite(positions).all():
            continue
        pairs = cKDTree(positions).query_pairs(within, output_type="ndarray")
        if not len(pairs):
            continue
        d = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
        j = int(np.argmin(d))
        if best is None or d[j] < best[1]:
            a, b = sorted((int(frame[pairs[j, 0], 1]), int(frame[pairs[j, 1], 1])))
            best = ((a, b), float(d[j]), float(t))
    return best


__all__ = ["closest_pair", "read_summary", "read_table"]
