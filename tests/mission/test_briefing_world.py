"""`visswarm-fly check` with a world: what is in it, each class's response in force, and the
world's warnings (mission/briefing_world.py); the bundled scenarios brief without one."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from tests.cli.invoke import invoke
from tests.sim.missions import mission_data, write_mission
from visswarm_fly.core.obstacles import Traffic
from visswarm_fly.mission.briefing import brief
from visswarm_fly.mission.bundled import resolve_mission
from visswarm_fly.mission.loader import load_mission, parse_mission

ROW = {"positions": [[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [12.0, 0.0, 10.0], [18.0, 0.0, 10.0]]}
FENCE = {"geofence": {"min": [-100.0, -100.0, -1.0], "max": [100.0, 100.0, 50.0]}}

# A world with every warning: agent 4 starts 1.5 m from a pole's surface, one target lies
# inside a box and one 5 m from it (within the swarm's extent, 9.5 m), an outsider leaves
# the geofence and another appears only after sim.duration.
BAD: dict[str, Any] = {
    "world": {
        "obstacles": [
            {"cylinder": {"center": [18.0, 2.0], "radius": 0.5, "bottom": 0.0, "top": 20.0}},
            {"box": {"min": [40.0, -5.0, 0.0], "max": [50.0, 5.0, 20.0]}},
            {"sphere": {"center": [0.0, 30.0, 10.0], "radius": 2.0}},
        ],
        "traffic": [
            {"id": 101, "radius": 1.0, "path": [[0.0, -150.0, 0.0, 10.0], [60.0, 0.0, 0.0, 10.0]]},
            {"id": 102, "radius": 2.0, "path": [[500.0, 0.0, 50.0, 10.0]]},
        ],
    },
    "steps": [
        {"at": 0.0, "name": "into the box", "target": {"agents": "all",
                                                        "position": [45.0, 0.0, 10.0]}},
        {"at": 30.0, "target": {"agents": "all", "position": [35.0, 0.0, 10.0]}},
    ],
}


def _bad() -> dict[str, Any]:
    return mission_data(swarm={"agents": 4, "radius": 0.5, "start": ROW}, flight=FENCE,
                        sim={"duration": 90.0}, **BAD)


@pytest.mark.parametrize("name", ["forest", "crossing", "gap"])
def test_the_bundled_scenarios_brief_their_world_without_a_warning(name: str) -> None:
    briefing = brief(load_mission(resolve_mission(Path(name))))
    assert briefing.warnings == ()
    text = "\n".join(briefing.lines)
    assert "\nworld:\n" in text
    assert "obstacle: law near, s_rep 100, range 30 m (along each pixel's ray), exponent 3, " \
           "band 0.1745 rad (10 deg), lookahead 1 s" in text
    assert "outsider: law area, s_rep 20, s_att 0, range 60 m (centre distance), " \
           "blind_spots none, noise_std 0 m" in text
    assert "peers: s_rep 80, s_att 2.7, response planar" in text
    expected = {
        "forest": ["obstacles: 25",
                   "25 cylinders (radius 0.3 m, 30 m tall), within x 29.7..70.3, "
                   "y -20.3..25.3, z 0..30 m", "outsiders: none"],
        "crossing": ["obstacles: none", "outsiders (world.traffic; in flight: ADS-B): 1",
                     "id 101: radius 1 m, present 10..70 s, from [-60, 0, 15] to [60, 0, 15] "
                     "(120 m in 1 leg(s), 2 m/s on average)"],
        "gap": ["2 boxes (size 10x20x20 m), within x 40..50, y -27..27, z 0..20 m"],
    }[name]
    for line in expected:
        assert line in text


def test_a_mission_without_a_world_has_no_world_lines() -> None:
    data = mission_data(swarm={"agents": 4, "radius": 0.5, "start": ROW})
    text = "\n".join(brief(parse_mission(data, "m.yaml")).lines)
    assert "world:" not in text and "obstacle:" not in text


def test_every_world_warning_of_a_bad_mission() -> None:
    warnings = brief(parse_mission(_bad(), "m.yaml")).warnings
    assert warnings == (
        "world: agent 4 starts within 2 m of an obstacle's surface (agent 4: 1.50 m from "
        "world.obstacles[0]): the obstacle law pushes hard from the first tick",
        "step 0 (into the box): target [45, 0, 10] is inside world.obstacles[1] (-5.00 m from "
        "its surface): no agent can reach it without touching it",
        "step 1: target [35, 0, 10] is 5.00 m from world.obstacles[1]'s surface, within the "
        "swarm's extent (9.5 m): the swarm gathers about it, some agents against the obstacle",
        "note: world.traffic[0] (id 101): part of its path is outside the geofence (from "
        "[-150, 0, 10] at 0 s): the agents do not follow it there; it is drawn and measured "
        "wherever it is",
        "world.traffic[1] (id 102): first present at 500 s, after sim.duration (90 s): never "
        "seen in the simulator",
    )


def test_an_outsider_with_a_swarm_agents_id_is_warned_of() -> None:
    # The loader refuses such a file; a mission built in code still gets the warning.
    mission = parse_mission(_bad(), "m.yaml")
    assert mission.world is not None
    ghost = Traffic(id=3, radius=1.0, path=((0.0, 0.0, 50.0, 10.0),))
    world = dataclasses.replace(mission.world, traffic=(ghost,))
    warnings = brief(dataclasses.replace(mission, world=world)).warnings
    assert ("world.traffic[0] (id 3): the id of a swarm agent: the agents ignore ADS-B "
            "reports of a swarm agent's id, so it is never seen") in warnings


def test_a_groups_own_class_response_is_listed() -> None:
    data = _bad()
    data["groups"] = [{"agents": [1, 2], "observation": {"classes": {
        "obstacle": {"law": "width", "s_rep": 110.0}, "outsider": None}}}]
    text = "\n".join(brief(parse_mission(data, "m.yaml")).lines)
    assert "groups[0] (agents 1, 2): obstacle: law width, s_rep 110, range 30 m (along each " \
           "pixel's ray), exponent 3, band 0.1745 rad (10 deg)" in text
    assert "groups[0] (agents 1, 2): outsider: not drawn (null): the agents are blind to it" \
        in text


def test_check_prints_the_world_and_its_warnings_and_exits_0(tmp_path: Path) -> None:
    path = write_mission(tmp_path / "bad.yaml", _bad())
    outcome = invoke(["check", str(path)])
    assert outcome.code == 0, outcome.err
    assert "\nworld:\n  obstacles: 3\n" in outcome.out
    assert "    1 cylinder (radius 0.5 m, 20 m tall)" in outcome.out
    assert "    1 sphere (radius 2 m)" in outcome.out
    assert "warnings (5):" in outcome.out
    assert "  note: world.traffic[0] (id 101)" in outcome.out
    assert invoke(["check", "forest"]).out.endswith("warnings: none\n")
