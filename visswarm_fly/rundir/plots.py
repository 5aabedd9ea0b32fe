"""The two pictures of a run directory, drawn from its CSVs (matplotlib Agg, no screen).

- `metrics.png`: three panels over time, like the figures of the model's papers: the
  distances d_min and d_avgmin with the 3 m safety line, the polarization, and the swarm
  speed; every fired mission step is a dotted vertical line through all panels, named
  ("index: name") in a strip above them; labels that would overlap are put on further rows.
- `trajectory.png`: top view (x east, y north, m) of every agent's path, a dot every 5 s,
  a circle at the start and a cross at the end (drawn over every path). Leaders (agents
  given a target by a step) are thick warm lines, followers thin cool ones; every target
  position is a star with its step's index; agent ids are written at the track ends (up to
  ID_LABELS_UP_TO agents; a bigger swarm is told apart only by the leader/follower legend).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from visswarm_fly.core.metrics import SAFETY_DISTANCE
from visswarm_fly.json_value import JsonObject
from visswarm_fly.rundir.fired_steps import fired_steps, step_time
from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS
from visswarm_fly.rundir.reading import read_summary, read_table

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.text import Text

MARKER_EVERY = 5.0  # s between the dots on trajectory.png
ID_LABELS_UP_TO = 60  # agents; more and the ids at the track ends would be a blot
STEP_LABEL_GID = "step-label"  # gid of the step names on metrics.png (tests find them by it)
AGENT_ID_GID = "agent-id"  # gid of the ids at the track ends on trajectory.png
_MAX_LINE_POINTS = 2000  # per agent path; denser paths are thinned before drawing
_MIN_STEP_ROWS = 3  # the strip is divided into at least this many rows (label height)
_MAX_STEP_ROWS = 5  # more and labels share a row (the strip is ~60 px high)
# zlib level 1: a third faster to write than the default 6, files ~30% larger (~70 kB).
_PNG = {"compress_level": 1}


def _steps(run_dir: Path) -> list[JsonObject]:
    return sorted(fired_steps(read_summary(run_dir)), key=step_time)


def _title(run_dir: Path) -> str:
    return str(read_summary(run_dir).get("mission", run_dir.name))


def _step_label(step: JsonObject) -> str:
    name = step.get("name") or step.get("how") or ""
    return f"{step.get('index', '?')}: {name}" if name else str(step.get("index", "?"))


def _use_agg() -> None:
    """matplotlib draws with Agg (to files, no screen); called before pyplot is imported."""
    import matplotlib

    matplotlib.use("Agg")


def _close(fig: Figure) -> None:
    """Let pyplot forget `fig` (a drawn and saved figure)."""
    import matplotlib.pyplot as plt

    plt.close(fig)


def _place_step_labels(fig: Figure, strip: Axes, steps: list[JsonObject]) -> list[Text]:
    """Name each step at its time in `strip`. A label goes on the first row where its
    horizontal extent (measured by the renderer) meets no label already there; as many
    rows as needed up to _MAX_STEP_ROWS, then the least crowded row. Rows run top down
    and share the strip's height; a label in the last fifth of the time axis is
    right-aligned at its line so that it stays inside the figure."""
    from matplotlib.transforms import offset_copy

    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    x_min, x_max = strip.get_xlim()
    spans: list[list[tuple[float, float]]] = []  # per row: (x0, x1) px of its labels
    placed: list[tuple[Text, int]] = []
    pad = 4.0  # px between neighbours in a row
    for step in steps:
        x = step_time(step)
        right = x > x_min + 0.8 * (x_max - x_min)
        text = strip.text(
            x, 0.5, _step_label(step), ha="right" if right else "left", va="center",
            fontsize=7, color="0.15", gid=STEP_LABEL_GID, clip_on=False,
            # x: time (2.5 pt off its line), y: fraction of the strip
            transform=offset_copy(
                strip.get_xaxis_transform(), fig, x=-2.5 if right else 2.5, units="points"
            ),
        )
        box = text.get_window_extent(renderer)
        crowding = [
            sum(box.x0 - pad < x1 and x0 < box.x1 + pad for x0, x1 in row) for row in spans
        ]
        if 0 in crowding:
            row = crowding.index(0)
        elif len(spans) < _MAX_STEP_ROWS:
            row = len(spans)
            spans.append([])
        else:
            row = crowding.index(min(crowding))
        spans[row].append((box.x0, box.x1))
        placed.append((text, row))
    rows = max(len(spans), _MIN_STEP_ROWS)
    for text, row in placed:
        text.set_y(1.0 - (row + 0.5) / rows)
    return [text for text, _ in placed]


def metrics_figure(run_dir: Path) -> Figure:
    """The figure of metrics.png (not saved; the caller closes it)."""
    _use_agg()
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    m = read_table(run_dir / "metrics.csv", METRICS_COLUMNS)
    steps = _steps(run_dir)
    t = m[:, 0]
    # Fixed margins: constrained_layout would cost as much as drawing the figure.
    fig, axes = plt.subplots(
        4, 1, figsize=(8, 7.6), sharex=True, gridspec_kw={"height_ratios": [0.34, 1, 1, 1]}
    )
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.07, top=0.95, hspace=0.08)
    strip, ax_d, ax_p, ax_s = axes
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
    if t.size:
        ax_s.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    strip.set_yticks([])
    strip.tick_params(axis="x", length=0)
    for side in ("left", "right", "top"):
        strip.spines[side].set_visible(False)
    strip.set_ylabel("steps", fontsize=8, rotation=0, ha="right", va="center")
    for step in steps:
        for ax in axes:
            ax.axvline(step_time(step), color="0.4", ls=":", lw=1.0)
    _place_step_labels(fig, strip, steps)
    for ax in axes[1:]:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{_title(run_dir)}: swarm metrics", fontsize=10)
    return fig


def draw_metrics(run_dir: Path, out: Path | None = None) -> Path:
    """metrics.png of `run_dir` from its metrics.csv (and steps from summary.json)."""
    run_dir = Path(run_dir)
    fig = metrics_figure(run_dir)
    path = Path(out) if out else run_dir / "metrics.png"
    fig.savefig(path, dpi=90, pil_kwargs=_PNG)
    _close(fig)
    return path


def _targets(steps: list[JsonObject]) -> tuple[set[int], list[tuple[str, list[float]]]]:
    """The ids of every agent a step gave a target (the leaders), and each target
    position with its step's index. Malformed entries (a hand-edited summary) are skipped."""
    leaders: set[int] = set()
    positions: list[tuple[str, list[float]]] = []
    for step in steps:
        target = step.get("target")
        if not isinstance(target, dict):
            continue
        agents = target.get("agents")
        if isinstance(agents, list):
            leaders.update(int(a) for a in agents if isinstance(a, int))
        pos = target.get("position")
        if not isinstance(pos, list) or len(pos) != 3:
            continue
        numbers = [v for v in pos if isinstance(v, int | float)]
        if len(numbers) == 3 and all(math.isfinite(v) for v in numbers):
            positions.append((str(step.get("index", "?")), [float(v) for v in numbers]))
    return leaders, positions


def trajectory_figure(run_dir: Path) -> Figure:
    """The figure of trajectory.png (not saved; the caller closes it)."""
    _use_agg()
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    run_dir = Path(run_dir)
    data = read_table(run_dir / "trajectory.csv", TRAJECTORY_COLUMNS)
    leaders, targets = _targets(_steps(run_dir))
    fig, ax = plt.subplots(figsize=(7, 7.3))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.11, top=0.95)
    # Group rows by id once (stable sort keeps each agent's rows in time order).
    data = data[np.argsort(data[:, 1], kind="stable")]
    ids, firsts = np.unique(data[:, 1], return_index=True)
    paths = np.split(data, firsts[1:]) if data.size else []
    is_leader = [int(i) in leaders for i in ids]
    n_lead = max(sum(is_leader), 1)
    n_follow = max(len(ids) - sum(is_leader), 1)
    warm, cool = plt.get_cmap("autumn"), plt.get_cmap("winter")
    colors, k_lead, k_follow = [], 0, 0
    for lead in is_leader:  # leaders red to orange, followers blue to green
        if lead:
            colors.append(warm(0.75 * k_lead / max(n_lead - 1, 1)))
            k_lead += 1
        else:
            colors.append(cool(k_follow / max(n_follow - 1, 1)))
            k_follow += 1
    lines, dots, dot_colors = [], [], []
    for rows, color in zip(paths, colors, strict=True):
        t, xy = rows[:, 0], rows[:, 2:4]
        step = max(1, len(t) // _MAX_LINE_POINTS)
        lines.append(np.vstack([xy[::step], xy[-1:]]))
        marks = np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, MARKER_EVERY))
        marks = marks[marks < len(t)]
        dots.append(xy[marks])
        dot_colors.extend([color] * len(marks))
    if paths:
        # One collection per kind, not one artist per agent: a 1000-agent run draws in ~1 s.
        for lead, width, alpha, z in ((False, 0.6, 0.45, 2.0), (True, 1.8, 0.9, 2.5)):
            kind = [k for k, is_lead in enumerate(is_leader) if is_lead == lead]
            if kind:  # followers first and faint, leaders over them
                ax.add_collection(LineCollection(
                    [lines[k] for k in kind], colors=[colors[k] for k in kind],
                    linewidths=width, alpha=alpha, zorder=z,
                ))
        every = np.concatenate(dots)
        ax.scatter(every[:, 0], every[:, 1], s=3, c=dot_colors, marker=".", zorder=3)
        starts = np.array([line[0] for line in lines])
        ends = np.array([p[-1, 2:4] for p in paths])
        ax.scatter(
            starts[:, 0], starts[:, 1], s=22, facecolors="none", edgecolors=colors, zorder=4
        )
        # Ends over everything (a long run's paths must not bury them), white-rimmed.
        ax.scatter(ends[:, 0], ends[:, 1], s=60, c="white", marker="x", lw=3.0, zorder=5)
        ax.scatter(ends[:, 0], ends[:, 1], s=40, c=colors, marker="x", lw=1.5, zorder=6)
        if len(ids) <= ID_LABELS_UP_TO:
            # Each id pushed away from the centre of the ends: a swarm that ends in a
            # cluster spreads its ids around it instead of stacking them.
            away = ends - ends.mean(axis=0)
            norms = np.hypot(away[:, 0], away[:, 1])
            for agent, end, d, norm in zip(ids, ends, away, norms, strict=True):
                ux, uy = (d / norm) if norm > 1e-6 else (0.7, 0.7)
                ax.annotate(
                    str(int(agent)), (float(end[0]), float(end[1])),
                    xytext=(7 * ux, 7 * uy), textcoords="offset points", fontsize=7,
                    ha="left" if ux >= 0 else "right", va="bottom" if uy >= 0 else "top",
                    zorder=7, gid=AGENT_ID_GID, color="0.1",
                )
    for index, (label, pos) in enumerate(targets):
        ax.scatter([pos[0]], [pos[1]], s=160, marker="*", c="gold", edgecolors="k",
                   lw=0.8, zorder=8)
        ax.annotate(f"target {label}", (pos[0], pos[1]), xytext=(6, -10 - 8 * (index % 2)),
                    textcoords="offset points", fontsize=7, zorder=8)
    ax.autoscale_view()
    n_leaders = sum(is_leader)
    handles = [
        Line2D([], [], color=warm(0.0), lw=1.8, label=f"leader ({n_leaders})"),
        Line2D([], [], color=cool(0.3), lw=0.6, label=f"follower ({len(ids) - n_leaders})"),
    ][(0 if n_leaders else 1) : (2 if n_leaders < len(ids) else 1)]
    handles += [
        Line2D([], [], color="0.3", marker="o", mfc="none", ls="", label="start"),
        Line2D([], [], color="0.3", marker="x", ls="", label="end (id beside it)"),
    ]
    if targets:
        handles.append(Line2D([], [], color="gold", marker="*", mec="k", ms=11, ls="",
                              label="target (step index)"))
    # Below the axes: it never hides a path (and "best" would cost ~0.2 s to find a place).
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.07),
              ncol=len(handles), fontsize=7, frameon=False, handlelength=1.5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_title(
        f"{_title(run_dir)}: paths from above (dots every {MARKER_EVERY:g} s)", fontsize=10
    )
    ax.grid(alpha=0.3)
    return fig


def draw_trajectory(run_dir: Path, out: Path | None = None) -> Path:
    """trajectory.png of `run_dir`: top view of every path from trajectory.csv."""
    run_dir = Path(run_dir)
    fig = trajectory_figure(run_dir)
    path = Path(out) if out else run_dir / "trajectory.png"
    fig.savefig(path, dpi=90, pil_kwargs=_PNG)
    _close(fig)
    return path


def redraw(run_dir: Path | str) -> tuple[Path, Path]:
    """Draw metrics.png and trajectory.png of `run_dir` from its CSVs."""
    run_dir = Path(run_dir)
    return draw_metrics(run_dir), draw_trajectory(run_dir)
