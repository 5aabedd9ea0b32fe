"""A tiny real sweep (4 agents, 4 s; 2 keys × 2 values × 2 seeds) as a user runs it.

`visswarm-fly sweep` in its own process, on `local` (2 worker processes) and on Dask (a
real LocalCluster of 2 worker processes): the same sweep.csv figures (only the wall-clock
columns differ); deleting one run directory and running again runs that one only; the
derived figures agree with computations of their own from each run's CSVs.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.sweep.tiny import write_tiny
from visswarm_fly.sweep.figures import WALL_CLOCK

TIMEOUT_S = 240.0  # generous: a busy 2-core machine


def sweep(
    sweep_file: Path, out: Path, *extra: str, workers: int = 2
) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "DASK_SCHEDULER_ADDRESS"}
    done = subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "sweep", str(sweep_file), "--out", str(out),
         "--workers", str(workers), *extra],
        capture_output=True, text=True, timeout=TIMEOUT_S, env=env, check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    return done


def rows(out: Path) -> list[dict[str, str]]:
    with (out / "sweep.csv").open(encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def figures(out: Path) -> list[dict[str, str]]:
    """sweep.csv without the wall-clock columns."""
    return [{k: v for k, v in row.items() if k not in WALL_CLOCK} for row in rows(out)]


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("sweep")
    out = folder / "local"
    done = sweep(write_tiny(folder), out)
    assert "8 run, 0 already done, 0 failed" in done.stdout, done.stdout
    return out


def test_local_sweep_writes_one_row_a_run_and_the_picture(local: Path) -> None:
    table = rows(local)
    assert len(table) == 8
    assert {row["run"] for row in table} == {p.name for p in local.glob("run-*")}
    for row in table:
        run = local / row["run"]
        assert (run / "summary.json").is_file() and not (run / "metrics.png").exists()  # no plots
        settings = json.loads((run / "settings.json").read_text())
        assert settings["settings"]["controller.s_att"] == float(row["controller.s_att"])
        assert json.loads((run / "summary.json").read_text())["seed"] == int(row["seed"])
    assert (local / "sweep.png").stat().st_size > 10_000
    # the figures vary with the settings (the tiny mission is not degenerate)
    assert {row["torn_apart"] for row in table} == {"0", "1"}
    assert {row["collided"] for row in table} == {"0", "1"}


def test_dask_sweep_gives_the_same_figures(local: Path) -> None:
    out = local.parent / "dask"
    done = sweep(local.parent / "sweep.yaml", out, "--engine", "dask")
    assert "8 run, 0 already done, 0 failed" in done.stdout and "on dask" in done.stdout
    assert figures(out) == figures(local)


def test_resume_runs_only_the_missing_and_unfinished_runs(local: Path) -> None:
    """One run directory deleted, one cut short (no summary.json: killed mid-run), one
    whose summary says it was interrupted (Ctrl-C): those three run again, only those."""
    out = local.parent / "resumed"
    shutil.copytree(local, out)
    names = [row["run"] for row in rows(out)]
    gone, killed, stopped = names[5], names[1], names[6]
    shutil.rmtree(out / gone)
    (out / killed / "summary.json").unlink()
    summary = json.loads((out / stopped / "summary.json").read_text())
    (out / stopped / "summary.json").write_text(json.dumps({**summary, "interrupted": True}))
    again = {gone, killed, stopped}
    before = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("run-*/summary.json")}
    done = sweep(local.parent / "sweep.yaml", out, workers=1)  # one process: less CPU
    assert "(3 to run, 5 already done)" in done.stdout
    assert "3 run, 5 already done, 0 failed" in done.stdout
    assert all(done.stdout.count(f"] {name} ") == 1 for name in again), done.stdout
    after = {p.parent.name: p.stat().st_mtime_ns for p in out.glob("run-*/summary.json")}
    assert {k: v for k, v in after.items() if k not in again} == {
        k: v for k, v in before.items() if k not in again
    }
    assert figures(out) == figures(local)  # deterministic by seed


def _table(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _groups(points: np.ndarray, reach: float) -> int:
    """Connected components by breadth-first search over all pairs within `reach`."""
    unseen, count = set(range(len(points))), 0
    while unseen:
        count += 1
        frontier = [unseen.pop()]
        while frontier:
            i = frontier.pop()
            near = {j for j in unseen if math.dist(points[i], points[j]) <= reach}
            unseen -= near
            frontier.extend(near)
    return count


def test_derived_figures_match_the_run_csvs(local: Path) -> None:
    for row in rows(local):
        run = local / row["run"]
        trajectory, metrics = _table(run / "trajectory.csv"), _table(run / "metrics.csv")
        summary = json.loads((run / "summary.json").read_text())
        # torn apart: the groups at the last instant, within observation.range
        last = trajectory[trajectory[:, 0] == trajectory[-1, 0]][:, 2:5]
        groups = _groups(last, float(row["observation.range"]))
        assert int(row["groups"]) == groups and int(row["torn_apart"]) == int(groups > 1)
        # collided: some pair closer than 3 m at some recorded instant
        closest = math.inf
        for t in np.unique(trajectory[:, 0]):
            p = trajectory[trajectory[:, 0] == t][:, 2:5]
            d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p)) * 1e9
            closest = min(closest, float(d.min()))
        assert int(row["collided"]) == int(closest < 3.0)
        assert float(row["min_dmin"]) == pytest.approx(closest, abs=1e-3)
        # time to target: centre of mass within until.com_within (1.0 m) of [2, 0, 20]
        com = trajectory.reshape(-1, 4, 8)[:, :, 2:5].mean(axis=1)
        t = trajectory.reshape(-1, 4, 8)[:, 0, 0]
        within = np.flatnonzero(np.linalg.norm(com - [2.0, 0.0, 20.0], axis=1) <= 1.0)
        if within.size:
            assert float(row["time_to_target"]) == pytest.approx(t[within[0]], abs=1e-3)
            arrived = [s for s in summary["steps_fired"] if s.get("name") == "arrived"]
            assert arrived and arrived[0]["time"] == pytest.approx(t[within[0]], abs=0.05)
        else:
            assert row["time_to_target"] == ""
        # oscillation: the spread of davgmin over the second half
        half = metrics[metrics[:, 0] >= metrics[-1, 0] / 2.0][:, 2]
        assert float(row["oscillation"]) == pytest.approx(float(np.std(half)), abs=1e-3)
