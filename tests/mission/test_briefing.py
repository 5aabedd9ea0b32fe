"""`visswarm-fly check`: what a mission will do, and each warning of what is legal but
probably not meant; `sim` prints the same warnings before it starts."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.cli.invoke import assert_refused, invoke
from tests.sim.missions import mission_data, write_mission
from visswarm_fly.mission.briefing import brief, ids_text
from visswarm_fly.mission.loader import parse_mission

ROW = {"positions": [[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [12.0, 0.0, 10.0], [18.0, 0.0, 10.0]]}


def _warnings(steps: list[dict[str, Any]], **sections: Any) -> tuple[str, ...]:
    data = mission_data(steps=steps, swarm={"agents": 4, "radius": 0.5, "start": ROW},
                        **sections)
    return brief(parse_mission(data, "m.yaml")).warnings


def test_a_plain_mission_has_no_warning_and_says_who_leads_at_the_start() -> None:
    data = mission_data(swarm={"agents": 4, "radius": 0.5, "start": ROW}, steps=[
        {"at": 0.0, "target": {"agents": [2, 3], "position": [30.0, 0.0, 10.0]}},
        {"at": 60.0, "land": {"agents": "all"}}], sim={"duration": 90.0})
    briefing = brief(parse_mission(data, "m.yaml"))
    assert briefing.warnings == ()
    text = "\n".join(briefing.lines)
    assert "followers (no target: held to the swarm by sight alone): agents 1, 4" in text
    assert "leaders (a target position): agents 2-3" in text
    assert "1: at 60 s: all 4 land" in text


def test_without_steps_every_agent_is_a_follower() -> None:
    data = mission_data(swarm={"agents": 4, "radius": 0.5, "start": ROW})
    text = "\n".join(brief(parse_mission(data, "m.yaml")).lines)
    assert "followers (no target: held to the swarm by sight alone): all 4" in text
    assert "steps: none" in text


@pytest.mark.parametrize(
    ("steps", "sections", "expected"),
    [
        ([{"at": 0.0, "release": {"agents": "all"}}], {},
         "step 0: release of all 4 without a target: a no-op"),
        ([{"at": 0.0, "takeoff": {"agents": "all", "altitude": 5.0}}], {},
         "step 0: takeoff reaches no one"),
        ([{"at": 1.0, "land": {"agents": "all"}}, {"at": 2.0, "land": {"agents": [1]}}], {},
         "step 1: comes after every agent has landed (step 0): it reaches no one"),
        ([{"at": 1.0, "land": {"agents": [1]}}, {"at": 2.0, "land": {"agents": [1]}}], {},
         "step 1: land reaches no one: every agent it names is on the ground"),
        ([{"at": 1.0, "target": {"agents": "all", "position": [0.0, 0.0, -5.0]}}], {},
         "step 0: target [0, 0, -5] is below the ground (z < 0): the agents refuse it"),
        ([{"at": 1.0, "target": {"agents": "all", "position": [90.0, 0.0, 10.0]}}],
         {"flight": {"geofence": {"min": [-10.0, -10.0, -1.0], "max": [40.0, 10.0, 20.0]}}},
         "step 0: target [90, 0, 10] is outside the geofence (flight.geofence)"),
        ([{"at": 1.0, "target": {"agents": [1], "position": [90.0, 0.0, 10.0]}}],
         {"controller": {"walls": {"min": [-20.0, -20.0, 0.0], "max": [40.0, 20.0, 30.0]}}},
         "is outside the walls [-20, -20, 0]..[40, 20, 30] (controller.walls)"),
        ([{"at": 1.0, "target": {"agents": "all", "position": [9.0, 0.0, 40.0]}}],
         {"controller": {"altitude_band": {"min": 5.0, "max": 30.0}}},
         "is outside the altitude band 5..30 m (controller.altitude_band)"),
        ([{"at": 200.0, "land": {"agents": "all"}}], {},
         "step 0: cannot fire before 200 s, after sim.duration (5 s)"),
        ([{"after": 3.0, "land": {"agents": [1]}}, {"after": 3.0, "land": {"agents": [2]}}], {},
         "step 1: cannot fire before 6 s, after sim.duration (5 s)"),
        ([{"until": {"com_within": 1.0}, "land": {"agents": "all"}}], {},
         "step 0: can never fire: com_within needs a target position from an earlier step"),
        ([{"at": 1.0, "swarm": {"agents": "all", "state": "off"}},
          {"at": 2.0, "target": {"agents": [1, 2], "position": [5.0, 5.0, 10.0]}}], {},
         "step 1: target refused by every agent it names: only with the swarm on"),
        ([{"at": 1.0, "land": {"agents": [1]}},
          {"at": 2.0, "swarm": {"agents": "all", "state": "on"}}], {},
         "step 1: swarm on refused by agent 1: on the ground"),
    ],
)
def test_each_warning(steps: list[dict[str, Any]], sections: dict[str, Any], expected: str) -> None:
    warnings = _warnings(steps, **sections)
    assert any(expected in w for w in warnings), warnings


def test_a_swarm_switched_on_again_is_a_swarm_of_followers() -> None:
    warnings = _warnings([
        {"at": 0.0, "target": {"agents": "all", "position": [5.0, 5.0, 10.0]}},
        {"at": 1.0, "swarm": {"agents": "all", "state": "off"}},
        {"at": 2.0, "swarm": {"agents": "all", "state": "on"}},
        {"at": 3.0, "release": {"agents": [4]}}])
    assert warnings == ("step 3: release of agent 4 without a target: a no-op (they are "
                        "followers already)",)


def test_a_large_swarm_without_a_range_is_warned_of_its_quadratic_cost() -> None:
    data = mission_data(swarm={"agents": 600, "radius": 0.5, "start": {
        "grid": {"shape": [30, 20, 1], "spacing": 6.0}}})
    warnings = brief(parse_mission(data, "big.yaml")).warnings
    assert len(warnings) == 1 and warnings[0].startswith("observation.range: 600 agents")
    assert "grows with the square of the agents" in warnings[0]
    data["observation"] = {"range": 15.0}
    assert brief(parse_mission(data, "big.yaml")).warnings == ()


def test_ids_are_folded_into_runs() -> None:
    assert ids_text([1, 2, 3, 5, 7, 8], 10) == "agents 1-3, 5, 7-8"
    assert ids_text([4], 10) == "agent 4"
    assert ids_text([1, 2], 2) == "all 2"


def test_check_prints_the_briefing_and_exits_0_with_warnings(tmp_path: Path) -> None:
    data = mission_data(swarm={"agents": 4, "radius": 0.5, "start": ROW},
                        steps=[{"at": 0.0, "release": {"agents": "all"}}])
    path = write_mission(tmp_path / "m.yaml", data)
    outcome = invoke(["check", str(path)])
    assert outcome.code == 0, outcome
    assert "warnings (1):" in outcome.out and "without a target: a no-op" in outcome.out
    clean = invoke(["check", "demo"])
    assert clean.code == 0 and "warnings: none" in clean.out, clean
    assert "holding their place (target here): all 5" in clean.out


def test_check_refuses_a_bad_file_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\nswarm: {agents: 2, radius: 0.5}\n")
    line = assert_refused(invoke(["check", str(path)]), ["check", str(path)])
    assert "bad.yaml: swarm.start: is required" in line


def test_sim_prints_the_same_warnings_before_it_starts(tmp_path: Path) -> None:
    data = mission_data(swarm={"agents": 4, "radius": 0.5, "start": ROW}, sim={"duration": 1.0},
                        steps=[{"at": 0.0, "release": {"agents": "all"}}])
    path = write_mission(tmp_path / "m.yaml", data)
    outcome = invoke(["sim", str(path), "--out", str(tmp_path / "run")])
    assert outcome.code == 0, outcome
    assert ("visswarm-fly sim: warning: step 0: release of all 4 without a target: a no-op"
            in outcome.err_lines[0])
