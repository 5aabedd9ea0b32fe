"""The picture of `visswarm-fly compare`: every run's metrics on the aligned time axis.

Four panels over the time since the alignment step (s), like metrics.png: d_min (with the
3 m safety line), d_avgmin, the polarization and the swarm speed (with the "moving"
threshold of the table's polarization). Each run has its own colour and line style; its
fired steps are vertical dotted lines of its colour through every panel, and each step
is named once ("index: name") in a strip above them, at the first run's time of it. The
legend names each run: its table letter, directory name and kind (sim or flight).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from visswarm_fly.json_value import JsonObject
from visswarm_fly.rundir.compare import Comparison, letter
from visswarm_fly.rundir.fired_steps import step_time
from visswarm_fly.rundir.plots import _close, _place_step_labels, _use_agg
from visswarm_fly.rundir.writer import SAFETY_DISTANCE

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_STYLES = ("-", "--", "-.", ":")
_PNG = {"compress_level": 9}  # one picture, often kept in docs: smallest file (~0.1 s more)
_PANELS = (  # (metrics.csv column, y label)
    (1, "$d_{min}$ [m]"),
    (2, "$d_{avgmin}$ [m]"),
    (3, "polarization"),
    (7, "swarm speed [m/s]"),
)


def _label_steps(c: Comparison) -> list[JsonObject]:
    """One entry per step for the strip: at the first run's aligned time that fired it."""
    labelled: list[JsonObject] = []
    for step in c.steps:
        time = next((t for t in step.times if t is not None), None)
        if time is not None:
            labelled.append({"index": step.index, "name": step.name, "time": time})
    return sorted(labelled, key=step_time)


def figure(c: Comparison) -> Figure:
    """The figure of the comparison (not saved; the caller closes it)."""
    _use_agg()
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        5, 1, figsize=(8, 9.4), sharex=True,
        gridspec_kw={"height_ratios": [0.34, 1, 1, 1, 1]},
    )
    legend_rows = -(-len(c.runs) // 3)
    fig.subplots_adjust(
        left=0.09, right=0.98, bottom=0.075 + 0.022 * legend_rows, top=0.95, hspace=0.08
    )
    strip, panels = axes[0], axes[1:]
    colors = plt.get_cmap("tab10")
    low, high = 0.0, 0.0
    for k, (run, shift) in enumerate(zip(c.runs, c.alignment.shifts, strict=True)):
        color, style = colors(k % 10), _STYLES[k % len(_STYLES)]
        t = run.metrics[:, 0] - shift
        low, high = min(low, float(t.min())), max(high, float(t.max()))
        for ax, (column, _) in zip(panels, _PANELS, strict=True):
            ax.plot(t, run.metrics[:, column], color=color, ls=style, lw=1.1,
                    label=f"{letter(k)}: {run.name} ({run.kind})")
        for step in run.steps:
            for ax in axes:
                ax.axvline(step.time - shift, color=color, ls=":", lw=0.9, alpha=0.7)
    for ax, (_, label) in zip(panels, _PANELS, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax_dmin, ax_davg, ax_pol, ax_speed = panels
    ax_dmin.axhline(SAFETY_DISTANCE, color="k", ls="--", lw=1.0)
    ax_dmin.set_ylim(bottom=0.0)
    ax_davg.set_ylim(bottom=0.0)
    ax_pol.set_ylim(-0.02, 1.02)
    ax_speed.axhline(c.moving_speed, color="0.3", ls="--", lw=0.8)
    ax_speed.set_ylim(bottom=0.0)
    name = f" ({c.alignment.name})" if c.alignment.name else ""
    ax_speed.set_xlabel(f"time since step {c.alignment.index}{name} [s]")
    ax_speed.set_xlim(low, high if high > low else low + 1.0)
    strip.set_yticks([])
    strip.tick_params(axis="x", length=0)
    for side in ("left", "right", "top"):
        strip.spines[side].set_visible(False)
    strip.set_ylabel("steps", fontsize=8, rotation=0, ha="right", va="center")
    _place_step_labels(fig, strip, _label_steps(c))
    handles, labels = ax_dmin.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 3), fontsize=8,
               frameon=False, bbox_to_anchor=(0.5, 0.0))
    missions = sorted({run.mission for run in c.runs if run.mission})
    title = " / ".join(missions) or "runs"
    fig.suptitle(
        f"{title}: {len(c.runs)} runs aligned at step {c.alignment.index}{name}; "
        f"safety {SAFETY_DISTANCE:g} m, moving > {c.moving_speed:g} m/s dashed",
        fontsize=10,
    )
    return fig


def draw(c: Comparison, out: Path) -> Path:
    """Write the comparison's picture to `out` (PNG)."""
    fig = figure(c)
    fig.savefig(out, dpi=90, pil_kwargs=_PNG)
    _close(fig)
    return Path(out)
