"""The two pictures of a run directory, drawn from its CSVs (matplotlib Agg, no screen).

- `metrics.png`: three panels over time, like the figures of the model's papers: the
  distances d_min and d_avgmin with the 3 m safety line, the polarization, and the swarm
  speed; every fired mission step is a dotted vertical line, labelled with its index.
- `trajectory.png`: top view (x east, y north, m) of every agent's path, a dot every 5 s,
  a circle at the start and a cross at the end.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from visswarm_fly.rundir.reading import read_summary, read_table
from visswarm_fly.rundir.writer import METRICS_COLUMNS, SAFETY_DISTANCE, TRAJECTORY_COLUMNS

MARKER_EVERY = 5.0  # s between the dots on trajectory.png
_MAX_LINE_POINTS = 2000  # per agent path; denser paths are thinned before drawing
# zlib level 1: a third faster to write than the default 6, files ~30% larger (~70 kB).
_PNG = {"compress_level": 1}


def _steps(run_dir: Path) -> list[dict[str, Any]]:
    steps: list[dict[str, Any]] = read_summary(run_dir).get("steps_fired", [])
    return steps


def _title(run_dir: Path) -> str:
    return str(read_summary(run_dir).get("mission", run_dir.name))


def draw_metrics(run_dir: Path, out: Path | None = None) -> Path:
    """metrics.png of `run_dir` from its metrics.csv (and steps from summary.json)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    m = read_table(run_dir / "metrics.csv", METRICS_COLUMNS)
    t = m[:, 0]
    # Fixed margins: constrained_layout would cost as much as drawing the figure.
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.07, top=0.95, hspace=0.08)
    ax_d, ax_p, ax_s = axes
    ax_d.plot(t, m[:, 1], color="tab:red", lw=1.2, label="$d_{min}$")
    ax_d.plot(t, m[:, 2], color="tab:blue", lw=1.2, label="$d_{avgmin}$")
    ax_d.axhline(SAFETY_DISTANCE, color="k", ls="--", lw=1.0, label="safety 3 m")
    ax_d.set_ylabel("distance [m]")
    ax_d.set_ylim(bottom=0.0)
    ax_d.legend(loc="lower right", fontsize=8, ncol=3)
    ax_p.plot(t, m[:, 3], color="tab:green", lw=1.2)
    ax_p.set_ylabel("polarization")
    ax_p.set_ylim(-0.02, 1.02)
    ax_s.plot(t, m[:, 7], color="tab:purple", lw=1.2)
    ax_s.set_ylabel("swarm speed [m/s]")
    ax_s.set_ylim(bottom=0.0)
    ax_s.set_xlabel("time [s]")
    for step in _steps(run_dir):
        x = float(step.get("time", 0.0))
        for ax in axes:
            ax.axvline(x, color="0.4", ls=":", lw=1.0)
        ax_d.annotate(
            str(step.get("index", "")),
            (x, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, -10),
            textcoords="offset points",
            fontsize=7,
            color="0.3",
        )
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{_title(run_dir)}: swarm metrics", fontsize=10)
    path = Path(out) if out else run_dir / "metrics.png"
    fig.savefig(path, dpi=90, pil_kwargs=_PNG)
    plt.close(fig)
    return path


def draw_trajectory(run_dir: Path, out: Path | None = None) -> Path:
    """trajectory.png of `run_dir`: top view of every path from trajectory.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    run_dir = Path(run_dir)
    data = read_table(run_dir / "trajectory.csv", TRAJECTORY_COLUMNS)
    fig, ax = plt.subplots(figsize=(7, 7))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.95)
    # Group rows by id once (stable sort keeps each agent's rows in time order).
    data = data[np.argsort(data[:, 1], kind="stable")]
    ids, firsts = np.unique(data[:, 1], return_index=True)
    cmap = plt.get_cmap("viridis")
    paths = np.split(data, firsts[1:]) if data.size else []
    colors = [cmap(k / max(len(ids) - 1, 1)) for k in range(len(paths))]
    lines, dots, dot_colors = [], [], []
    for rows, color in zip(paths, colors, strict=True):
        t, xy = rows[:, 0], rows[:, 2:4]
        step = max(1, len(t) // _MAX_LINE_POINTS)
        lines.append(xy[::step])
        marks = np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, MARKER_EVERY))
        marks = marks[marks < len(t)]
        dots.append(xy[marks])
        dot_colors.extend([color] * len(marks))
    if paths:
        # One collection per kind, not one artist per agent: a 1000-agent run draws in ~1 s.
        ax.add_collection(LineCollection(lines, colors=colors, linewidths=0.8, alpha=0.8))
        every = np.concatenate(dots)
        ax.scatter(every[:, 0], every[:, 1], s=4, c=dot_colors, marker=".")
        starts = np.array([line[0] for line in lines])
        ends = np.array([p[-1, 2:4] for p in paths])
        ax.scatter(starts[:, 0], starts[:, 1], s=25, facecolors="none", edgecolors=colors)
        ax.scatter(ends[:, 0], ends[:, 1], s=25, c=colors, marker="x")
        ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_title(
        f"{_title(run_dir)}: paths from above (o start, x end, dots every {MARKER_EVERY:g} s)",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    path = Path(out) if out else run_dir / "trajectory.png"
    fig.savefig(path, dpi=90, pil_kwargs=_PNG)
    plt.close(fig)
    return path


def redraw(run_dir: Path | str) -> tuple[Path, Path]:
    """Draw metrics.png and trajectory.png of `run_dir` from its CSVs."""
    run_dir = Path(run_dir)
    return draw_metrics(run_dir), draw_trajectory(run_dir)
