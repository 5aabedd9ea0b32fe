"""The two pictures of a run directory, drawn on small hand-written run dirs: step labels
named and never overlapping (their text boxes from the renderer), the agents' ids at the
track ends, leaders told apart from followers, targets marked."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.text import Text

from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS
from visswarm_fly.rundir.plots import (
    AGENT_ID_GID,
    STEP_LABEL_GID,
    metrics_figure,
    redraw,
    trajectory_figure,
)

STEPS = [  # two pairs fire together, a long name, one near the end
    {"index": 0, "time": 0.0, "how": "at", "name": "leaders go",
     "target": {"agents": [1, 2], "position": [8.0, 0.0, 10.0]}},
    {"index": 1, "time": 0.0, "how": "after", "name": "everyone faster"},
    {"index": 2, "time": 5.0, "how": "timeout", "name": "release the first leader now",
     "release": {"agents": [1]}},
    {"index": 3, "time": 5.0, "how": "after", "name": "second leader back home",
     "target": {"agents": [2], "position": [0.0, 0.0, 10.0]}},
    {"index": 4, "time": 9.5, "how": "condition", "name": "land"},
]


def _run_dir(path: Path, agents: int = 4, seconds: int = 10) -> Path:
    path.mkdir()
    traj, metrics = [",".join(TRAJECTORY_COLUMNS)], [",".join(METRICS_COLUMNS)]
    for k in range(seconds * 10 + 1):
        t = k / 10
        for i in range(1, agents + 1):
            traj.append(f"{t},{i},{i * 3 + 0.5 * t},{0.2 * i * t},10,0.5,0.2,0")
        metrics.append(f"{t},3.5,4.0,0.9,0.5,0.2,0,0.54,{t},{t},10")
    (path / "trajectory.csv").write_text("\n".join(traj) + "\n")
    (path / "metrics.csv").write_text("\n".join(metrics) + "\n")
    (path / "summary.json").write_text(json.dumps({"mission": "tiny", "steps_fired": STEPS}))
    return path


def _texts(fig: plt.Figure, gid: str) -> list[Text]:
    return [t for t in fig.findobj(Text) if t.get_gid() == gid]


def test_step_labels_are_named_and_never_overlap(tmp_path: Path) -> None:
    fig = metrics_figure(_run_dir(tmp_path / "run"))
    try:
        labels = _texts(fig, STEP_LABEL_GID)
        assert [t.get_text() for t in labels] == [
            f"{s['index']}: {s['name']}" for s in STEPS
        ]
        renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
        boxes = [t.get_window_extent(renderer) for t in labels]
        figure_box = fig.bbox
        for k, a in enumerate(boxes):
            assert figure_box.x0 <= a.x0 and a.x1 <= figure_box.x1, labels[k].get_text()
            for b in boxes[k + 1:]:
                assert not a.overlaps(b), (labels[k].get_text(), a, b)
        # and they sit in their own strip, above the curves of the top panel
        strip, top = fig.axes[0], fig.axes[1]
        assert all(box.y0 >= top.get_window_extent(renderer).y1 for box in boxes)
        assert strip.get_ylabel() == "steps"
    finally:
        plt.close(fig)


def test_many_steps_at_once_get_rows_of_their_own(tmp_path: Path) -> None:
    run = _run_dir(tmp_path / "run", seconds=2)
    burst = [{"index": k, "time": 1.0, "how": "after", "name": f"step number {k}"}
             for k in range(5)]
    (run / "summary.json").write_text(json.dumps({"steps_fired": burst}))
    fig = metrics_figure(run)
    try:
        renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
        boxes = [t.get_window_extent(renderer) for t in _texts(fig, STEP_LABEL_GID)]
        assert len(boxes) == 5
        for k, a in enumerate(boxes):
            assert all(not a.overlaps(b) for b in boxes[k + 1:]), k
        strip = fig.axes[0].get_window_extent(renderer)
        assert all(strip.y0 <= b.y0 and b.y1 <= strip.y1 + 1 for b in boxes)
        line_x = fig.axes[0].transData.transform((1.0, 0.0))[0]
        assert all(0 < b.x0 - line_x < 10 for b in boxes)  # just right of the step's line
    finally:
        plt.close(fig)


def test_trajectory_has_ids_legend_leaders_and_targets(tmp_path: Path) -> None:
    fig = trajectory_figure(_run_dir(tmp_path / "run"))
    try:
        ax = fig.axes[0]
        assert sorted(t.get_text() for t in _texts(fig, AGENT_ID_GID)) == ["1", "2", "3", "4"]
        legend = ax.get_legend()
        assert legend is not None
        names = [t.get_text() for t in legend.get_texts()]
        assert names[:2] == ["leader (2)", "follower (2)"]
        assert "target (step index)" in names
        targets = [t.get_text() for t in ax.texts if t.get_text().startswith("target")]
        assert targets == ["target 0", "target 3"]
        # leaders over followers, thicker; end markers over every path
        leader_lines, follower_lines = sorted(ax.collections[:2], key=lambda c: -c.get_zorder())
        assert np.max(leader_lines.get_linewidth()) > np.max(follower_lines.get_linewidth())
        path_top = max(c.get_zorder() for c in ax.collections[:3])
        ends = [c for c in ax.collections if c.get_zorder() >= 5]
        assert ends and all(c.get_zorder() > path_top for c in ends)
    finally:
        plt.close(fig)


def test_redraw_writes_both_pictures_and_a_big_swarm_gets_no_id_blot(tmp_path: Path) -> None:
    run = _run_dir(tmp_path / "big", agents=80, seconds=2)
    metrics_png, trajectory_png = redraw(run)
    assert metrics_png.stat().st_size > 0 and trajectory_png.stat().st_size > 0
    fig = trajectory_figure(run)
    try:
        assert _texts(fig, AGENT_ID_GID) == []
        assert fig.axes[0].get_legend() is not None
    finally:
        plt.close(fig)
