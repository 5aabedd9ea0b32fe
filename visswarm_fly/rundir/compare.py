"""Several run directories on one time axis, and a table of their differences (pure).

The decisions of `visswarm-fly compare`, with no I/O: the shell (`compare_command`) reads
each run directory into a `Run` (summary.json's fired steps, metrics.csv, each agent's
last row of trajectory.csv) and this module

- aligns the runs at one mission step (`choose_alignment`): by default the first step
  of the first run whose action is not `takeoff` (a flight spends its first seconds on
  the ground and climbing, a simulation may start in the air: the first step after
  takeoff is the first instant both have in common); `--align` names another step by
  its index or its name. Every run must have fired that step; each run's clock is then
  shifted so that the step fires at t = 0 in all of them;
- computes per run (`figures_of`), over the whole run, as summary.json does: min d_min,
  mean d_avgmin (finite rows), the polarization while moving (mean over the metric rows
  whose swarm speed is above `moving_speed`, MOVING_SPEED = 0.3 m/s by default: the
  speed below which the missions call the swarm stopped; a hovering swarm's headings
  are noise), the final centre of mass (of every agent's last position in
  trajectory.csv, landed ones too: summary.json's `final_com`) and its distance to the
  first run's, and the duration (first to last recorded instant);
- lays the table out in aligned columns (`table`): one row per mission step (its fire
  time on the aligned axis in each run, and each run's difference to the first) and
  one row per figure.

Units: s, m, m/s; positions local ENU.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from visswarm_fly.errors import InputError, quoted

FloatArray = npt.NDArray[np.float64]

MOVING_SPEED = 0.3  # m/s: swarm speed above which the polarization counts as "while moving"
TAKEOFF = "takeoff"  # the action key of the steps the default alignment skips

# metrics.csv columns used here (rundir.layout.METRICS_COLUMNS)
_T, _DMIN, _DAVGMIN, _POLARIZATION, _SPEED = 0, 1, 2, 3, 7


@dataclass(frozen=True)
class FiredStep:
    """One entry of summary.json's `steps_fired`: step `index` fired at `time` (s, the
    run's own clock); `action` its mission key (None in runs that did not record it)."""

    index: int
    time: float
    name: str = ""
    action: str | None = None

    @property
    def label(self) -> str:
        return f"{self.index}: {self.name}" if self.name else str(self.index)


@dataclass(frozen=True)
class Run:
    """What `compare` needs of one run directory.

    `metrics`: metrics.csv rows (t, dmin, davgmin, polarization, vx, vy, vz, speed, com_x,
    com_y, com_z); `final_positions`: (agents, 3) each agent's last position (m);
    `start`/`end`: first and last recorded instant (s); `kind`: "sim", "flight" or "run"
    (summary.json does not say)."""

    path: str
    name: str
    kind: str
    mission: str
    steps: tuple[FiredStep, ...]
    metrics: FloatArray
    final_positions: FloatArray
    start: float
    end: float

    def fired(self, index: int) -> FiredStep | None:
        return next((s for s in self.steps if s.index == index), None)


@dataclass(frozen=True)
class Alignment:
    """The step every run is aligned on, and each run's fire time of it (s, own clock):
    a run's aligned time is its time minus its shift."""

    index: int
    name: str
    shifts: tuple[float, ...]


@dataclass(frozen=True)
class RunFigures:
    """One run's figures: m, m, -, m (x, y, z), s; None where the run has no value."""

    min_dmin: float | None
    mean_davgmin: float | None
    polarization_moving: float | None
    final_com: tuple[float, float, float] | None
    duration: float


@dataclass(frozen=True)
class StepTimes:
    """A mission step's fire time on the aligned axis (s) in each run (None: not fired)."""

    index: int
    name: str
    times: tuple[float | None, ...]


@dataclass(frozen=True)
class Comparison:
    runs: tuple[Run, ...]
    alignment: Alignment
    steps: tuple[StepTimes, ...]
    figures: tuple[RunFigures, ...]
    com_distances: tuple[float | None, ...]  # m, each run's final com to the first run's
    moving_speed: float


# --------------------------------------------------------------------------- alignment


def _fired_list(run: Run) -> str:
    listed = ", ".join(step.label for step in run.steps[:8])
    more = ", ..." if len(run.steps) > 8 else ""
    return f"fired: {listed}{more}" if listed else "no step fired"


def _first_after_takeoff(run: Run) -> FiredStep:
    for step in sorted(run.steps, key=lambda s: (s.time, s.index)):
        if step.action != TAKEOFF:
            return step
    raise InputError(f"{run.path}: --align: no step after takeoff fired ({_fired_list(run)})")


def _named(run: Run, align: str) -> FiredStep | None:
    """The step `align` names in `run`: its index (a whole number) or its name (exact,
    else ignoring case); the first to fire when several share the name."""
    text = align.strip()
    if text.isdigit():
        return run.fired(int(text))
    ordered = sorted(run.steps, key=lambda s: (s.time, s.index))
    return next((s for s in ordered if s.name == text), None) or next(
        (s for s in ordered if s.name.casefold() == text.casefold()), None
    )


def choose_alignment(runs: Sequence[Run], align: str | None = None) -> Alignment:
    """The step to align on: `align` (an index or a step name) or, by default, the first
    run's first step after takeoff; found by its index in every other run. InputError
    naming the run that did not fire it."""
    first = runs[0]
    if align is None:
        chosen = _first_after_takeoff(first)
    else:
        found = _named(first, align)
        if found is None:
            raise InputError(
                f"{first.path}: --align: no fired step {quoted(align)} ({_fired_list(first)})"
            )
        chosen = found
    shifts = [chosen.time]
    for run in runs[1:]:
        step = run.fired(chosen.index)
        if step is None:
            raise InputError(
                f"{run.path}: --align: step {chosen.label} did not fire in this run "
                f"({_fired_list(run)})"
            )
        shifts.append(step.time)
    return Alignment(chosen.index, chosen.name, tuple(shifts))


# --------------------------------------------------------------------------- figures


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def figures_of(run: Run, moving_speed: float = MOVING_SPEED) -> RunFigures:
    """The figures of one run (see the module docstring for their definitions)."""
    m = run.metrics
    dmin = m[:, _DMIN][np.isfinite(m[:, _DMIN])]
    davgmin = m[:, _DAVGMIN][np.isfinite(m[:, _DAVGMIN])]
    moving = (m[:, _SPEED] > moving_speed) & np.isfinite(m[:, _POLARIZATION])
    com: tuple[float, float, float] | None = None
    if run.final_positions.shape[0]:
        x, y, z = (float(c) for c in run.final_positions.mean(axis=0))
        com = (x, y, z)
    return RunFigures(
        min_dmin=float(dmin.min()) if dmin.size else None,
        mean_davgmin=float(davgmin.mean()) if davgmin.size else None,
        polarization_moving=float(m[moving, _POLARIZATION].mean()) if moving.any() else None,
        final_com=com,
        duration=run.end - run.start,
    )


def _distance(a: tuple[float, ...] | None, b: tuple[float, ...] | None) -> float | None:
    if a is None or b is None:
        return None
    return _finite_or_none(math.dist(a, b))


def compare(
    runs: Sequence[Run], align: str | None = None, moving_speed: float = MOVING_SPEED
) -> Comparison:
    """The comparison of `runs` (at least two) aligned at `align` (see choose_alignment)."""
    if len(runs) < 2:
        where = runs[0].path if runs else "compare"
        raise InputError(f"{where}: RUN_DIR: compare needs at least two run directories")
    alignment = choose_alignment(runs, align)
    names: dict[int, str] = {}
    for run in runs:
        for step in run.steps:
            names.setdefault(step.index, step.name)
    steps = tuple(
        StepTimes(
            index,
            names[index],
            tuple(
                None if (s := run.fired(index)) is None else s.time - shift
                for run, shift in zip(runs, alignment.shifts, strict=True)
            ),
        )
        for index in sorted(names)
    )
    figures = tuple(figures_of(run, moving_speed) for run in runs)
    distances = tuple(_distance(f.final_com, figures[0].final_com) for f in figures)
    return Comparison(tuple(runs), alignment, steps, figures, distances, moving_speed)


# --------------------------------------------------------------------------- table


def letter(k: int) -> str:
    """The table's name of run k: A, B, ..., Z, then R27, R28, ..."""
    return chr(ord("A") + k) if k < 26 else f"R{k + 1}"


def _cell(value: float | None, digits: int = 2) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    text = f"{value:.{digits}f}"
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text  # no "-0.00"


def _rows(c: Comparison) -> list[tuple[str, list[float | None], int]]:
    """(label, value per run, digits) of every row of the table."""
    rows: list[tuple[str, list[float | None], int]] = []
    for step in c.steps:
        name = f" {step.name}" if step.name else ""
        rows.append((f"step {step.index}{name} [s]", list(step.times), 2))
    f = c.figures
    rows += [
        ("min d_min [m]", [x.min_dmin for x in f], 2),
        ("mean d_avgmin [m]", [x.mean_davgmin for x in f], 2),
        (f"polarization (speed > {c.moving_speed:g} m/s)", [x.polarization_moving for x in f], 3),
    ]
    for axis, name in enumerate("xyz"):
        coms = [None if x.final_com is None else x.final_com[axis] for x in f]
        rows.append((f"final com {name} [m]", coms, 2))
    rows.append((f"final com to {letter(0)}'s [m]", list(c.com_distances), 2))
    rows.append(("duration [s]", [x.duration for x in f], 1))
    return rows


def table(c: Comparison) -> str:
    """The comparison as text: the runs, the alignment, then one row per step and figure
    with each run's value and its difference to the first run (columns aligned)."""
    width = max(len(run.name) for run in c.runs)
    lines = [
        f"{letter(k)}  {run.name:<{width}}  {run.kind:<6}  {run.path}"
        for k, run in enumerate(c.runs)
    ]
    shifts = ", ".join(
        f"{letter(k)} {shift:.2f} s" for k, shift in enumerate(c.alignment.shifts)
    )
    name = f" ({c.alignment.name})" if c.alignment.name else ""
    lines += [f"aligned at step {c.alignment.index}{name}: t = 0 at {shifts}", ""]
    header = ["", *(letter(k) for k in range(len(c.runs)))]
    header += [f"{letter(k)}-{letter(0)}" for k in range(1, len(c.runs))]
    body: list[list[str]] = [header]
    for label, values, digits in _rows(c):
        is_distance = label.startswith("final com to")
        diffs = [
            "" if is_distance else _cell(
                None if v is None or values[0] is None else v - values[0], digits
            )
            for v in values[1:]
        ]
        body.append([label, *(_cell(v, digits) for v in values), *diffs])
    widths = [max(len(row[k]) for row in body) for k in range(len(header))]
    for row in body:
        cells = [row[0].ljust(widths[0])] + [
            cell.rjust(widths[k]) for k, cell in enumerate(row[1:], start=1)
        ]
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


__all__ = [
    "MOVING_SPEED",
    "Alignment",
    "Comparison",
    "FiredStep",
    "Run",
    "RunFigures",
    "StepTimes",
    "choose_alignment",
    "compare",
    "figures_of",
    "letter",
    "table",
]
