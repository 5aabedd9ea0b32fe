"""The last bad inputs: each refused with one line naming file or argument, field and
problem (exit 2), or warned of, at its cause."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.invoke import assert_refused, invoke
from tests.sim.missions import make_mission, mission_data, simulate, write_mission
from visswarm_fly.decisions.lifecycle import Lifecycle, Request, State
from visswarm_fly.mission.physical import point_refusal
from visswarm_fly.orders import Goto, Target
from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS

ROW = {"positions": [[0.0, 0.0, 10.0], [6.0, 0.0, 10.0]]}


def _run_dir(path: Path, trajectory_row: str) -> Path:
    path.mkdir()
    (path / "metrics.csv").write_text(",".join(METRICS_COLUMNS) + "\n" + ",".join(["0.0"] * 11)
                                      + "\n1.0," + ",".join(["0.0"] * 10) + "\n")
    (path / "trajectory.csv").write_text(",".join(TRAJECTORY_COLUMNS) + "\n0.0,1,0,0,10,0,0,0\n"
                                         + trajectory_row + "\n")
    (path / "summary.json").write_text('{"mission": "x", "radius": 0.5}')
    return path


@pytest.mark.parametrize("row", ["1.0,1,1e308,-1e308,1e308,0,0,0", "1.0,1,inf,0,10,0,0,0",
                                 "1.0,1,0,0,10,-inf,0,0"])
@pytest.mark.parametrize("command", ["plot", "view", "animate", "compare"])
def test_a_run_directory_that_cannot_be_drawn_is_refused_in_one_line(
    tmp_path: Path, command: str, row: str
) -> None:
    run = _run_dir(tmp_path / "run", row)
    argv = {
        "plot": ["plot", str(run)],
        "view": ["view", str(run)],
        "animate": ["animate", str(run), "-o", str(tmp_path / "a.gif")],
        "compare": ["compare", str(run), str(run), "-o", str(tmp_path / "c.png")],
    }[command]
    line = assert_refused(invoke(argv), argv)
    assert f"{run / 'trajectory.csv'}: row 2: " in line and "not a value a run writes" in line


def test_an_absurd_start_jitter_is_refused_by_name(tmp_path: Path) -> None:
    start = {"grid": {"shape": [2, 1, 1], "spacing": 6.0}, "jitter": 1e6}
    path = write_mission(tmp_path / "m.yaml", mission_data(swarm={"agents": 2, "radius": 0.5,
                                                                  "start": start}))
    for command in ("sim", "check"):
        argv = [command, str(path)]
        line = assert_refused(invoke(argv), argv)
        assert "swarm.start.jitter: must be <= 100" in line


def test_the_start_checks_run_on_the_starts_as_flown_after_jitter(tmp_path: Path) -> None:
    start = {"grid": {"shape": [2, 1, 1], "spacing": 6.0, "center": [0.0, 0.0, 10.0]},
             "jitter": 20.0}
    path = write_mission(tmp_path / "m.yaml", mission_data(swarm={"agents": 2, "radius": 0.5,
                                                                  "start": start}))
    for command in ("sim", "check"):
        argv = [command, str(path), *(["--out", str(tmp_path / "r")] if command == "sim" else [])]
        line = assert_refused(invoke(argv), argv)
        assert "swarm.start.jitter (20 m, drawn with sim.seed 0): agent " in line
        assert "starts below the ground" in line


def test_an_underground_target_is_refused_by_the_command_line() -> None:
    argv = ["mission", "target", "0", "0", "-1000", "--insecure"]
    line = assert_refused(invoke(argv), argv)
    assert "argument Z: must be >= 0 m (below the ground), got -1000" in line


def test_a_target_outside_the_mission_s_geofence_is_refused_before_sending() -> None:
    argv = ["mission", "target", "0", "500", "10", "--mission", "demo", "--insecure"]
    line = assert_refused(invoke(argv), argv)
    assert "target refused: [0, 500, 10] is outside the geofence (flight.geofence)" in line
    assert "nothing sent" in line


def test_a_point_outside_the_limits_is_refused_by_the_lifecycle_with_the_reason() -> None:
    mission = make_mission(swarm={"agents": 2, "radius": 0.5, "start": ROW},
                           flight={"geofence": {"min": [-20.0, -20.0, -1.0],
                                                "max": [20.0, 20.0, 20.0]}})
    for point, problem in (((0.0, 0.0, -1000.0), "below the ground"),
                           ((0.0, 50.0, 10.0), "outside the geofence")):
        for order, state in ((Target(point), State.SWARM), (Goto(point), State.HOLD)):
            reason = point_refusal(mission, order.kind, point, 1)
            assert reason.startswith(f"{order.kind} refused: ") and problem in reason
            life = Lifecycle(state)
            decision = life.request(Request(order, unsafe=reason))
            assert not decision.accepted and decision.reason == reason and life.state is state
    assert point_refusal(mission, "target", (5.0, 5.0, 10.0), 1) == ""


def test_the_simulator_s_agents_refuse_an_underground_step_as_flight_does(tmp_path: Path) -> None:
    dig = {"at": 1.0, "name": "dig", "target": {"agents": "all", "position": [0, 0, -1000]}}
    swarm = {"agents": 2, "radius": 0.5, "start": ROW}
    mission = make_mission(swarm=swarm, sim={"duration": 2.0}, steps=[dig])
    refused = simulate(tmp_path, mission).summary["refused"]
    got = [(r["step"], r["agent"], r["kind"]) for r in refused]
    assert got == [(0, 1, "target"), (0, 2, "target")]
    assert refused[0]["reason"] == "target refused: [0, 0, -1000] is below the ground (z < 0)"


@pytest.mark.parametrize("neighbour", [["0", "0", "0"], ["0.1", "0", "0"], ["0.6", "0.6", "0"]])
def test_a_neighbour_overlapping_the_observer_is_refused(
    tmp_path: Path, neighbour: list[str]
) -> None:
    argv = ["observe", "--neighbour", *neighbour, "--out", str(tmp_path / "o.png")]
    line = assert_refused(invoke(argv), argv)
    assert "closer than two radii (1 m, --radius 0.5): the spheres overlap" in line
    assert not (tmp_path / "o.png").exists()


def test_a_neighbour_file_row_overlapping_the_observer_is_refused(tmp_path: Path) -> None:
    rows = tmp_path / "n.csv"
    rows.write_text("x,y,z\n3,0,0\n0.2,0,0\n")
    argv = ["observe", "--file", str(rows), "--out", str(tmp_path / "o.png")]
    line = assert_refused(invoke(argv), argv)
    assert f"{rows}: neighbour 2: 0.2 m from the observer" in line


def test_an_integer_px4_parameter_takes_whole_numbers_only(tmp_path: Path) -> None:
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text("params:\n  COM_OBL_RC_ACT: 2.5\n")
    argv = ["sitl", "--fleet", str(fleet), "--count", "1"]
    line = assert_refused(invoke(argv), argv)
    assert f"{fleet}: params.COM_OBL_RC_ACT: PX4 gives it an integer type (INT32)" in line


def test_a_large_swarm_without_a_range_is_warned_of_before_it_runs(tmp_path: Path) -> None:
    start = {"grid": {"shape": [30, 20, 1], "spacing": 6.0}}
    path = write_mission(tmp_path / "m.yaml", mission_data(
        swarm={"agents": 600, "radius": 0.5, "start": start}, sim={"duration": 0.05}))
    outcome = invoke(["sim", str(path), "--out", str(tmp_path / "run")], timeout=120.0)
    assert outcome.code == 0, outcome
    first = outcome.err_lines[0]
    assert first.startswith("visswarm-fly sim: warning: observation.range: 600 agents without")
    assert "each look at every other" in first
