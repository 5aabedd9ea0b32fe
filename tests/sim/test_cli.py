"""`visswarm-fly sim` and `visswarm-fly plot` through the real command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.sim.missions import mission_data, write_mission
from visswarm_fly.cli import main
from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS

SUMMARY_KEYS = {
    "mission", "agents", "duration", "min_dmin", "mean_davgmin", "pairs_below_3m",
    "steps_fired", "final_com", "version",
}


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d["controller"].update(s_repp=1.0), "controller.s_repp"),
        (lambda d: d["controller"].update(s_rep="strong"), "controller.s_rep"),
        (lambda d: d["sim"].update(control_hz=7), "sim.control_hz"),
        (lambda d: d["swarm"].update(agents=5), "swarm.start.grid.shape"),
        (lambda d: d.update(steps=[{"at": 1, "land": {"agents": [9]}}]), "steps[0].land.agents"),
    ],
)
def test_bad_mission_exits_2_with_one_line_naming_file_and_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: object, field: str
) -> None:
    data = mission_data()
    change(data)  # type: ignore[operator]
    path = write_mission(tmp_path / "bad.yaml", data)
    assert main(["sim", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _one_error_line(capsys)
    assert str(path) in line and field in line
    assert not (tmp_path / "out").exists()


def test_missing_file_and_bad_arguments_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", str(tmp_path / "nope.yaml")]) == 2
    assert "nope.yaml" in _one_error_line(capsys)
    path = write_mission(tmp_path / "ok.yaml", mission_data())
    for argv, flag in ((["--agents", "0"], "--agents"), (["--duration", "-1"], "--duration")):
        with pytest.raises(SystemExit) as exit_info:  # refused by argparse, before loading
            main(["sim", str(path), *argv])
        assert exit_info.value.code == 2
        assert flag in _one_error_line(capsys)


def test_run_directory_has_exactly_the_contracted_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_mission(
        tmp_path / "m.yaml",
        mission_data(steps=[{"at": 0.5, "target": {"agents": "all", "position": [5, 0, 10]}}]),
    )
    out = tmp_path / "run"
    assert main(["sim", str(path), "--out", str(out), "--duration", "2", "--seed", "3"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert len(printed) == 1 and str(out) in printed[0]  # piped: no bar, one summary line
    for name in ("trajectory.csv", "metrics.csv", "summary.json", "metrics.png", "trajectory.png"):
        assert (out / name).stat().st_size > 0, name
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header == ",".join(TRAJECTORY_COLUMNS) == "t,id,x,y,z,vx,vy,vz"
    header = (out / "metrics.csv").read_text().splitlines()[0]
    assert header == ",".join(METRICS_COLUMNS)
    assert header == "t,dmin,davgmin,polarization,vx,vy,vz,speed,com_x,com_y,com_z"
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= SUMMARY_KEYS
    assert summary["agents"] == 4 and summary["duration"] == 2.0 and summary["seed"] == 3
    assert summary["steps_fired"] == [{
        "index": 0, "time": 0.5, "how": "at", "action": "target",
        "target": {"agents": [1, 2, 3, 4], "position": [5.0, 0.0, 10.0]},
    }]
    metrics = np.loadtxt(out / "metrics.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(summary["final_com"], metrics[-1, 8:11], atol=1e-4)
    assert summary["min_dmin"] == pytest.approx(metrics[:, 1].min(), abs=1e-4)


def test_agents_override_regrids_with_the_same_spacing(tmp_path: Path) -> None:
    path = write_mission(tmp_path / "m.yaml", mission_data())
    out = tmp_path / "run"
    assert main(["sim", str(path), "--out", str(out), "--duration", "0.1", "--agents", "9"]) == 0
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    first = rows[rows[:, 0] == 0.0]
    assert first.shape[0] == 9
    np.testing.assert_allclose(first[:, 2:5].mean(axis=0), [0.0, 0.0, 10.0], atol=1e-9)
    np.testing.assert_allclose(sorted(set(first[:, 2])), [-6.0, 0.0, 6.0])  # 3x3, 6 m apart


def test_plot_redraws_both_pictures_from_the_csvs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_mission(tmp_path / "m.yaml", mission_data())
    out = tmp_path / "run"
    assert main(["sim", str(path), "--out", str(out), "--duration", "1"]) == 0
    for name in ("metrics.png", "trajectory.png"):
        (out / name).unlink()
    capsys.readouterr()
    assert main(["plot", str(out)]) == 0
    assert (out / "metrics.png").stat().st_size > 10_000
    assert (out / "trajectory.png").stat().st_size > 10_000
    assert main(["plot", str(tmp_path / "empty")]) == 2
    assert "metrics.csv" in _one_error_line(capsys)


def test_an_existing_run_is_kept_unless_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_mission(tmp_path / "m.yaml", mission_data())
    out = tmp_path / "run"
    assert main(["sim", str(path), "--out", str(out), "--duration", "0.2"]) == 0
    before = (out / "summary.json").read_text()
    capsys.readouterr()
    assert main(["sim", str(path), "--out", str(out), "--duration", "0.4"]) == 2
    assert "--force" in _one_error_line(capsys)
    assert (out / "summary.json").read_text() == before
    assert main(["sim", str(path), "--out", str(out), "--duration", "0.4", "--force"]) == 0
    assert json.loads((out / "summary.json").read_text())["duration"] == pytest.approx(0.4)


def test_default_run_names_are_fresh_and_safe(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    data = mission_data()
    data["name"] = "../../escape/x"
    path = write_mission(tmp_path / "m.yaml", data)
    for _ in range(2):  # the same second twice: two directories
        assert main(["sim", str(path), "--duration", "0.1"]) == 0
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all(r.startswith("escape_x-") for r in runs), runs
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.yaml", "runs"]
    data["name"] = "a\x00b"
    path = write_mission(tmp_path / "m.yaml", data)
    assert main(["sim", str(path), "--duration", "0.1"]) == 2
    assert "name: must be" in _one_error_line(capsys)


def test_an_unsafe_run_warns_with_the_count_and_the_closest_pair(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    start = {"positions": [[0.0, 0.0, 10.0], [1.5, 0.0, 10.0], [20.0, 0.0, 10.0]]}
    data = mission_data(swarm={"agents": 3, "radius": 0.5, "start": start})
    path = write_mission(tmp_path / "close.yaml", data)
    assert main(["sim", str(path), "--out", str(tmp_path / "run"), "--duration", "0.2"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "1 pair(s)" in err[0] and "agents 1 and 2" in err[0] and "3 m" in err[0], err
    path = write_mission(tmp_path / "safe.yaml", mission_data())
    assert main(["sim", str(path), "--out", str(tmp_path / "safe"), "--duration", "0.2"]) == 0
    assert capsys.readouterr().err == ""


def test_the_cost_is_estimated_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_mission(tmp_path / "m.yaml", mission_data())
    out = tmp_path / "run"
    assert main(["sim", str(path), "--out", str(out), "--agents", "100000"]) == 2
    line = _one_error_line(capsys)
    assert "GiB" in line and "set observation.range" in line
    assert not out.exists()
