"""sweep.csv (one row a run, in plan order) and sweep.png (each figure against the settings).

sweep.csv: `run` (the run directory), the varied keys, `seed_index`, `seed`, then the
figures (the sweep file's `collect`, else every figure the runs gave, in first-seen order),
and `error` when a run failed. Empty cells: no value (a figure a run could not give).

sweep.png, per figure (the `collect` list, else `figures.PLOTTED_BY_DEFAULT`): with two
varied keys a heat map of the mean over seeds (first key across, second up; each cell
printed as mean ± standard deviation); otherwise the mean over seeds against the first
key with a band of ± one standard deviation and every seed's value as a dot, one line
for each combination of the other keys.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from visswarm_fly.json_value import JsonValue
from visswarm_fly.sweep.figures import PLOTTED_BY_DEFAULT
from visswarm_fly.sweep.plan import Run, shown_value
from visswarm_fly.sweep.spec import SweepSpec
from visswarm_fly.sweep.worker import Result

if TYPE_CHECKING:
    from matplotlib.axes import Axes

FloatArray = npt.NDArray[np.float64]

_OWN_COLUMNS = ("run", "seed_index", "seed", "error")  # summary `seed` is the row's seed


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, list | tuple | dict):
        return json.dumps(value)
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return str(value)


def figure_names(spec: SweepSpec, results: Sequence[Result]) -> list[str]:
    """The figure columns: `collect`, else every figure any run gave (first-seen order)."""
    if spec.collect is not None:
        return [name for name in spec.collect if name not in _OWN_COLUMNS]
    names: dict[str, None] = {}
    for result in results:
        names.update(dict.fromkeys(result.figures))
    return [name for name in names if name not in _OWN_COLUMNS and name not in spec.keys]


def write_csv(path: Path, spec: SweepSpec, runs: Sequence[Run], results: dict[str, Result]) -> None:
    """sweep.csv: one row per run of `runs` that has a result."""
    figures = figure_names(spec, list(results.values()))
    failed = any(r.error for r in results.values())
    header = ["run", *spec.keys, "seed_index", "seed", *figures, *(["error"] if failed else [])]
    with path.open("w", newline="", encoding="utf-8") as handle:
        out = csv.writer(handle, lineterminator="\n")
        out.writerow(header)
        for run in runs:
            result = results.get(run.run_id)
            if result is None:
                continue
            row = [run.run_id, *(shown_value(v) for _, v in run.settings), run.seed_index, run.seed]
            row += [_cell(result.figures.get(name)) for name in figures]
            out.writerow(row + ([result.error or ""] if failed else []))


def _number(value: object) -> float:
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, int | float):
        return float(value)
    return math.nan


def _axis(values: tuple[JsonValue, ...]) -> tuple[FloatArray, list[str] | None]:
    """Plot positions of a key's values: the numbers themselves, else 0, 1, ... + labels."""
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.float64), None
    return np.arange(len(values), dtype=np.float64), [shown_value(v) for v in values]


def _table(
    spec: SweepSpec, runs: Sequence[Run], results: dict[str, Result], name: str
) -> FloatArray:
    """(values of key 0, ..., values of key k-1, seeds) array of the figure (nan: none)."""
    shape = [len(values) for _, values in spec.vary] + [len(spec.seeds)]
    table = np.full(shape, np.nan)
    index = {key: {repr(v): i for i, v in enumerate(values)} for key, values in spec.vary}
    for run in runs:
        result = results.get(run.run_id)
        if result is None:
            continue
        at = tuple(index[key][repr(value)] for key, value in run.settings)
        table[(*at, run.seed_index)] = _number(result.figures.get(name))
    return table


def _stats(cells: FloatArray) -> tuple[FloatArray, FloatArray]:
    counted = np.isfinite(cells).sum(axis=-1)
    total = np.where(np.isfinite(cells), cells, 0.0).sum(axis=-1)
    mean = np.where(counted > 0, total / np.maximum(counted, 1), np.nan)
    spread = np.sqrt(
        np.where(np.isfinite(cells), (cells - mean[..., None]) ** 2, 0.0).sum(axis=-1)
        / np.maximum(counted, 1)
    )
    return mean, np.where(counted > 0, spread, np.nan)


def _heat(ax: Axes, spec: SweepSpec, table: FloatArray, name: str) -> None:
    (key_x, xs), (key_y, ys) = spec.vary
    mean, spread = _stats(table)
    image = ax.imshow(mean.T, origin="lower", aspect="auto", cmap="viridis")
    ax.figure.colorbar(image, ax=ax, shrink=0.85)
    ax.set_xticks(range(len(xs)), [shown_value(v) for v in xs], fontsize=7)
    ax.set_yticks(range(len(ys)), [shown_value(v) for v in ys], fontsize=7)
    ax.set_xlabel(key_x)
    ax.set_ylabel(key_y)
    if len(xs) * len(ys) <= 64:
        for i, j in itertools.product(range(len(xs)), range(len(ys))):
            if math.isfinite(mean[i, j]):
                shade = float(np.asarray(image.norm(mean[i, j])))  # 0..1 of the colour map
                bright = shade > 0.6  # viridis is light at the top
                ax.text(i, j, f"{mean[i, j]:.3g}\n±{spread[i, j]:.2g}", ha="center",
                        va="center", fontsize=6, color="k" if bright else "w")
    ax.set_title(f"{name} (mean over seeds)", fontsize=9)


def _lines(ax: Axes, spec: SweepSpec, table: FloatArray, name: str) -> None:
    key_x, xs = spec.vary[0]
    positions, labels = _axis(xs)
    rest = spec.vary[1:]
    for combo in itertools.product(*(range(len(v)) for _, v in rest)):
        where: tuple[slice | int, ...] = (slice(None), *combo)
        cells = table[where]  # (values of key 0, seeds)
        mean, spread = _stats(cells)
        tag = ", ".join(
            f"{k.split('.')[-1]}={shown_value(v[i])}" for (k, v), i in zip(rest, combo, strict=True)
        )
        line = ax.plot(positions, mean, marker="o", ms=3, label=tag or None)[0]
        ax.fill_between(positions, mean - spread, mean + spread, color=line.get_color(), alpha=0.2)
        for s in range(cells.shape[1]):
            ax.plot(positions, cells[:, s], ".", color=line.get_color(), alpha=0.35, ms=3)
    if labels is not None:
        ax.set_xticks(positions, labels, fontsize=7)
    ax.set_xlabel(key_x)
    ax.set_title(f"{name} (mean ± sd over {len(spec.seeds)} seeds)", fontsize=9)
    if rest:
        ax.legend(fontsize=6)
    ax.grid(alpha=0.3)


def plot_png(
    path: Path, spec: SweepSpec, runs: Sequence[Run], results: dict[str, Result]
) -> list[str]:
    """Draw sweep.png; the figures drawn (those with at least one number)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    wanted = list(spec.collect) if spec.collect is not None else list(PLOTTED_BY_DEFAULT)
    tables = {name: _table(spec, runs, results, name) for name in wanted}
    drawn = [name for name, table in tables.items() if np.isfinite(table).any()]
    if not drawn:
        return []
    columns = min(3, len(drawn))
    rows = math.ceil(len(drawn) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.4 * columns, 3.4 * rows), squeeze=False)
    for ax, name in zip(axes.flat, drawn, strict=False):
        if len(spec.vary) == 2:
            _heat(ax, spec, tables[name], name)
        else:
            _lines(ax, spec, tables[name], name)
    for ax in list(axes.flat)[len(drawn) :]:
        ax.set_visible(False)
    fig.suptitle(f"sweep {spec.name}: {len(runs)} runs", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return drawn


__all__ = ["figure_names", "plot_png", "write_csv"]
