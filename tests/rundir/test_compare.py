"""`visswarm-fly compare` on real `visswarm-fly sim` runs of small missions: the table's
values against figures computed here from the CSVs, the alignment's shifts (table and
picture), the PNG, and every bad invocation refused with one line (exit 2, no picture)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tests.cli.invoke import assert_refused, invoke
from visswarm_fly.rundir.compare import MOVING_SPEED, Comparison, FiredStep, Run, compare, table
from visswarm_fly.rundir.compare_command import load_run

REPO = Path(__file__).resolve().parents[2]


def _mission(name: str, go_after: float, seed: int, duration: float, **controller: Any) -> Any:
    steps = [
        {"at": 0.0, "name": "take off", "takeoff": {"agents": "all", "altitude": 4.0}},
        {"after": go_after, "name": "go", "target": {"agents": "all", "position": [20, 0, 4]}},
        {"after": 5.0, "name": "loose", "release": {"agents": "all"}},
    ]
    return {
        "name": name,
        "swarm": {
            "agents": 3, "radius": 0.5,
            "start": {"positions": [[0, 0, 4], [6, 0, 4], [3, 5, 4]], "jitter": 0.2},
        },
        "observation": {"noise_std": 0.05},
        "controller": {"response": "planar", **controller},
        "sim": {"duration": duration, "seed": seed},
        "steps": steps if go_after >= 0 else steps[:1],
    }


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Real sim runs: `a`; `b` (another seed and s_att, "go" 3 s later, longer); `takeoff`
    (a mission of nothing but its takeoff); `flight` (a copy of `a` whose summary says
    the ground station wrote it)."""
    root = tmp_path_factory.mktemp("compare")
    made = {}
    for key, data in {
        "a": _mission("pair", 4.0, 0, 16.0),
        "b": _mission("pair", 7.0, 5, 20.0, s_att=2.5),
        "takeoff": _mission("pair", -1.0, 0, 6.0),
    }.items():
        path = root / f"{key}.yaml"
        path.write_text(yaml.safe_dump(data), encoding="utf-8")
        out = root / f"run-{key}"
        outcome = invoke(["sim", str(path), "--out", str(out)], timeout=240)
        assert outcome.code == 0, outcome
        made[key] = out
    flight = root / "run-flight"
    shutil.copytree(made["a"], flight)
    summary = json.loads((flight / "summary.json").read_text())
    summary["source"] = "flight"
    (flight / "summary.json").write_text(json.dumps(summary))
    made["flight"] = flight
    return made


# --------------------------------------------------------------------------- figures


def _independent(run: Path) -> dict[str, Any]:
    """The figures of a run from its CSVs, computed without the compare module."""
    metrics = np.loadtxt(run / "metrics.csv", delimiter=",", skiprows=1)
    trajectory = np.loadtxt(run / "trajectory.csv", delimiter=",", skiprows=1)
    last: dict[int, tuple[float, np.ndarray]] = {}
    for row in trajectory:
        agent = int(row[1])
        if agent not in last or row[0] >= last[agent][0]:
            last[agent] = (row[0], row[2:5])
    speed, polarization = metrics[:, 7], metrics[:, 3]
    moving = speed > MOVING_SPEED  # nan speeds compare False
    times = np.concatenate([metrics[:, 0], trajectory[:, 0]])
    steps = json.loads((run / "summary.json").read_text())["steps_fired"]
    return {
        "min_dmin": float(np.nanmin(metrics[:, 1])),
        "mean_davgmin": float(np.nanmean(metrics[:, 2])),
        "polarization_moving": float(np.mean(polarization[moving])),
        "final_com": np.mean([p for _, p in last.values()], axis=0),
        "duration": float(times.max() - times.min()),
        "steps": {s["index"]: s["time"] for s in steps},
        "moving_rows": int(moving.sum()),
    }


def _table_rows(out: str) -> dict[str, list[str]]:
    """The table printed by compare: label -> its cells (the label's words dropped)."""
    rows: dict[str, list[str]] = {}
    for line in out.splitlines():
        if "  " not in line.strip():
            continue
        label, _, cells = line.partition("  ")
        rows[label.strip()] = cells.split()
    return rows


def test_the_table_holds_the_figures_of_the_csvs(runs: dict[str, Path], tmp_path: Path) -> None:
    a, b = _independent(runs["a"]), _independent(runs["b"])
    assert a["moving_rows"] > 30 and b["moving_rows"] > 30  # the premise: both flew
    png = tmp_path / "ab.png"
    outcome = invoke(["compare", str(runs["a"]), str(runs["b"]), "-o", str(png)])
    assert outcome.code == 0, outcome
    assert outcome.err == ""
    rows = _table_rows(outcome.out)
    assert outcome.out.splitlines()[0].split()[:3] == ["A", "run-a", "sim"]
    assert outcome.out.splitlines()[1].split()[:3] == ["B", "run-b", "sim"]
    assert rows[""] == ["A", "B", "B-A"]

    def check(label: str, x: float, y: float, digits: int = 2) -> None:
        tolerance = 0.51 * 10**-digits
        got = [float(v) for v in rows[label]]
        assert got[0] == pytest.approx(x, abs=tolerance), label
        assert got[1] == pytest.approx(y, abs=tolerance), label
        assert got[2] == pytest.approx(y - x, abs=2 * tolerance), label

    check("min d_min [m]", a["min_dmin"], b["min_dmin"])
    check("mean d_avgmin [m]", a["mean_davgmin"], b["mean_davgmin"])
    check("polarization (speed > 0.3 m/s)", a["polarization_moving"],
          b["polarization_moving"], 3)
    for axis, name in enumerate("xyz"):
        check(f"final com {name} [m]", a["final_com"][axis], b["final_com"][axis])
    distance = float(np.linalg.norm(a["final_com"] - b["final_com"]))
    assert [float(v) for v in rows["final com to A's [m]"]] == pytest.approx(
        [0.0, distance], abs=0.006
    )
    check("duration [s]", a["duration"], b["duration"], 1)
    # aligned at "go" (step 1), the first step after the takeoff: 3 s later in B
    assert b["steps"][1] - a["steps"][1] == pytest.approx(3.0, abs=0.05)
    assert rows["step 0 take off [s]"][2] != "0.00"
    for index, name in ((0, "take off"), (1, "go"), (2, "loose")):
        check(f"step {index} {name} [s]", a["steps"][index] - a["steps"][1],
              b["steps"][index] - b["steps"][1])
    assert outcome.out.strip().splitlines()[-1] == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert 10_000 < png.stat().st_size < 200_000


def test_the_figures_match_the_csvs_and_the_summaries_exactly(runs: dict[str, Path]) -> None:
    loaded = [load_run(runs[k], k) for k in ("a", "b")]
    c = compare(loaded)
    for run, figures in zip(("a", "b"), c.figures, strict=True):
        mine = _independent(runs[run])
        summary = json.loads((runs[run] / "summary.json").read_text())
        assert figures.min_dmin == pytest.approx(mine["min_dmin"], abs=1e-12)
        assert figures.mean_davgmin == pytest.approx(mine["mean_davgmin"], abs=1e-12)
        assert figures.polarization_moving == pytest.approx(mine["polarization_moving"], abs=1e-12)
        assert figures.final_com == pytest.approx(tuple(mine["final_com"]), abs=1e-12)
        assert figures.duration == pytest.approx(mine["duration"], abs=1e-12)
        # the same as what the run itself recorded (summary.json rounds to 4 decimals)
        assert figures.min_dmin == pytest.approx(summary["min_dmin"], abs=1e-4)
        assert figures.mean_davgmin == pytest.approx(summary["mean_davgmin"], abs=1e-4)
        assert figures.final_com == pytest.approx(tuple(summary["final_com"]), abs=1e-4)
        assert figures.duration == pytest.approx(summary["duration"], abs=1e-4)


def test_the_moving_threshold_selects_the_rows(runs: dict[str, Path]) -> None:
    loaded = [load_run(runs[k], k) for k in ("a", "b")]
    metrics = np.loadtxt(runs["a"] / "metrics.csv", delimiter=",", skiprows=1)
    for threshold in (0.0, 0.8):
        c = compare(loaded, moving_speed=threshold)
        expected = metrics[metrics[:, 7] > threshold, 3]
        assert c.figures[0].polarization_moving == pytest.approx(float(expected.mean()))
    assert compare(loaded, moving_speed=99.0).figures[0].polarization_moving is None


# --------------------------------------------------------------------------- alignment


def _step_rows(c: Comparison) -> dict[int, tuple[float | None, ...]]:
    return {s.index: s.times for s in c.steps}


def test_alignment_by_index_and_by_name_shifts_each_run(runs: dict[str, Path]) -> None:
    loaded = [load_run(runs[k], k) for k in ("a", "b")]
    fired = [{s.index: s.time for s in run.steps} for run in loaded]
    for align, index in ((None, 1), ("1", 1), ("go", 1), ("GO", 1), ("loose", 2), ("0", 0)):
        c = compare(loaded, align)
        assert c.alignment.index == index, align
        assert c.alignment.shifts == (fired[0][index], fired[1][index])
        for step, times in _step_rows(c).items():
            assert times == pytest.approx(
                (fired[0][step] - fired[0][index], fired[1][step] - fired[1][index])
            )
            if step == index:
                assert times == (0.0, 0.0)
    # aligned at the takeoff, B's "go" is 3 s after A's (it waits 7 s, not 4)
    times = compare(loaded, "0").steps[1].times
    assert times[1] - times[0] == pytest.approx(3.0, abs=0.05)  # type: ignore[operator]


def test_the_picture_draws_every_run_on_the_aligned_axis(runs: dict[str, Path]) -> None:
    from matplotlib import pyplot as plt

    from visswarm_fly.rundir.compare_plot import figure

    loaded = [load_run(runs[k], k) for k in ("a", "flight", "b")]
    c = compare(loaded, "loose")
    fig = figure(c)
    try:
        panels = fig.axes[1:5]
        for ax, column in zip(panels, (1, 2, 3, 7), strict=True):
            lines = [line for line in ax.get_lines() if len(line.get_xdata()) > 2]
            assert len(lines) == 3
            for line, run, shift in zip(lines, loaded, c.alignment.shifts, strict=True):
                np.testing.assert_allclose(line.get_xdata(), run.metrics[:, 0] - shift)
                np.testing.assert_array_equal(line.get_ydata(), run.metrics[:, column])
        # every run's steps marked at their aligned times (vertical lines: 2 x points)
        marks = sorted(
            round(float(line.get_xdata()[0]), 6) for line in panels[0].get_lines()
            if len(line.get_xdata()) == 2 and line.get_xdata()[0] == line.get_xdata()[1]
        )
        expected = sorted(
            round(s.time - shift, 6)
            for run, shift in zip(loaded, c.alignment.shifts, strict=True)
            for s in run.steps
        )
        assert marks == expected
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
        assert legend == ["A: a (sim)", "B: flight (flight)", "C: b (sim)"]
        assert "time since step 2 (loose)" in panels[-1].get_xlabel()
    finally:
        plt.close(fig)


def test_three_runs_each_compared_to_the_first(
    runs: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    outcome = invoke(["compare", str(runs["a"]), str(runs["flight"]), str(runs["b"])])
    assert outcome.code == 0, outcome
    rows = _table_rows(outcome.out)
    assert rows[""] == ["A", "B", "C", "B-A", "C-A"]
    assert outcome.out.splitlines()[1].split()[:3] == ["B", "run-flight", "flight"]
    # the flight is a copy of A: no difference anywhere
    figures = [label for label in rows if label.endswith(("]", "m/s)"))]
    assert len(figures) == 3 + 8  # 3 steps, 8 figures
    for label in figures:
        if not label.startswith("final com to"):
            assert float(rows[label][3]) == 0.0, label
    assert (tmp_path / "compare.png").stat().st_size > 10_000  # the default picture


# --------------------------------------------------------------------------- refusals


def _bad_run(path: Path, source: Path, **changes: str) -> Path:
    shutil.copytree(source, path)
    for name, text in changes.items():
        (path / name.replace("_", ".")).write_text(text)
    return path


def test_every_bad_invocation_is_one_line_and_exit_2(
    runs: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    a, b, takeoff = str(runs["a"]), str(runs["b"]), str(runs["takeoff"])
    (tmp_path / "file").write_text("x")
    (tmp_path / "empty").mkdir()
    header = _bad_run(tmp_path / "header", runs["a"], metrics_csv="a,b\n1,2\n")
    index = _bad_run(tmp_path / "index", runs["a"],
                     summary_json='{"steps_fired": [{"index": "x", "time": 1.0}]}')
    no_rows = _bad_run(tmp_path / "norows", runs["a"], metrics_csv=(
        (runs["a"] / "metrics.csv").read_text().splitlines()[0] + "\n"))
    out = tmp_path / "out"
    out.mkdir()
    monkeypatch.chdir(out)  # a case that wrongly ran would write compare.png here
    cases = [
        (["compare"], "RUN_DIR"),
        (["compare", a], "at least two"),
        (["compare", a, str(tmp_path / "missing")], "missing: RUN_DIR: no such directory"),
        (["compare", a, str(tmp_path / "file")], "not a directory"),
        (["compare", a, str(tmp_path / "empty")], "summary.json: missing"),
        (["compare", a, str(header)], "header"),
        (["compare", a, str(index)], "steps_fired[0]: index"),
        (["compare", a, str(no_rows)], "metrics.csv: rows"),
        (["compare", a, takeoff], f"{takeoff}: --align: step 1: go did not fire"),
        (["compare", takeoff, a], f"{takeoff}: --align: no step after takeoff fired"),
        (["compare", a, b, "--align", "99"], f"{a}: --align: no fired step '99'"),
        (["compare", a, b, "--align", "nope"], "fired: 0: take off, 1: go, 2: loose"),
        (["compare", a, b, "--align"], "--align"),
        (["compare", a, b, "--align", " "], "--align"),
        (["compare", a, b, "-o", str(tmp_path)], "is a directory"),
        (["compare", a, b, "-o", str(tmp_path / "nofolder" / "x.png")], "does not exist"),
        (["compare", a, b, "--moving-speed", "-1"], "--moving-speed"),
        (["compare", a, b, "--moving-speed", "nan"], "--moving-speed"),
        (["compare", a, b, "--bogus"], "--bogus"),
    ]
    for argv, needle in cases:
        line = assert_refused(invoke(argv), argv)
        assert needle in line, (argv, line)
    assert list(out.iterdir()) == []


def test_refused_as_a_real_process(runs: dict[str, Path], tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "compare", str(runs["a"]),
         str(runs["takeoff"]), "-o", str(tmp_path / "x.png")],
        capture_output=True, text=True, cwd=REPO, timeout=120,
    )
    assert result.returncode == 2, result
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and "did not fire" in lines[0] and "Traceback" not in result.stderr
    assert not (tmp_path / "x.png").exists()


# --------------------------------------------------------------------------- the table


def _hand_run(name: str, steps: list[FiredStep], speed: float) -> Run:
    t = np.arange(0.0, 10.0, 0.5)
    metrics = np.zeros((t.size, 11))
    metrics[:, 0], metrics[:, 1], metrics[:, 2] = t, 4.0, 5.0
    metrics[:, 3], metrics[:, 7] = 0.5, speed
    return Run(path=f"runs/{name}", name=name, kind="run", mission="m", steps=tuple(steps),
               metrics=metrics, final_positions=np.array([[1.0, 2.0, 3.0]]),
               start=0.0, end=9.5)


def test_the_table_lines_up_and_marks_what_a_run_lacks() -> None:
    # runs recorded before steps named their action: the default is their first step
    first = _hand_run("first", [FiredStep(0, 1.0, "up"), FiredStep(1, 4.0, "on")], 1.0)
    second = _hand_run("second-with-a-long-name", [FiredStep(0, 2.5, "up")], 0.1)
    c = compare([first, second])
    assert (c.alignment.index, c.alignment.shifts) == (0, (1.0, 2.5))
    text = table(c)
    lines = text.splitlines()
    body = lines[lines.index("") + 1:]
    assert len({len(line) for line in body if not line.startswith("final com to")}) == 1
    rows = _table_rows(text)
    assert rows["step 1 on [s]"] == ["3.00", "-", "-"]  # not fired in B
    assert rows["polarization (speed > 0.3 m/s)"] == ["0.500", "-", "-"]  # B never moved
    assert rows["final com to A's [m]"] == ["0.00", "0.00"]
    assert rows["duration [s]"] == ["9.5", "9.5", "0.0"]
    assert lines[1].split()[:3] == ["B", "second-with-a-long-name", "run"]
