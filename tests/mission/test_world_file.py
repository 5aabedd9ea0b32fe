"""The mission file's world: obstacles, traffic, per-class responses, and one-line errors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from visswarm_fly.core.obstacles import Box, Cylinder, Sphere, Traffic, World
from visswarm_fly.core.params import DEFAULT_CLASS_RESPONSES, ClassResponse
from visswarm_fly.mission.loader import MissionError, load_mission

MINIMAL = """\
swarm:
  agents: 4
  start:
    grid: {shape: [2, 2, 1], spacing: 6.0}
"""

# The example of the contract, verbatim.
CONTRACT_WORLD = """\
world:
  obstacles:
    - cylinder: {center: [20.0, 5.0], radius: 0.4, bottom: 0.0, top: 15.0}
    - box: {min: [30.0, -10.0, 0.0], max: [32.0, 10.0, 8.0]}
    - sphere: {center: [10.0, 0.0, 12.0], radius: 1.5}
  traffic:
    - id: 101
      radius: 1.0
      path: [[0.0, -60.0, 0.0, 15.0], [40.0, 60.0, 0.0, 15.0]]   # [t s, x, y, z] local ENU
observation:
  classes:
    obstacle: {s_rep: 80.0, s_att: 0.0, range: 30.0}
    outsider: {s_rep: 120.0, s_att: 0.0, range: 60.0}
"""


def write(tmp_path: Path, text: str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def error_of(tmp_path: Path, text: str) -> str:
    path = write(tmp_path, text)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    message = str(info.value)
    assert "\n" not in message, "errors are one line"
    assert message.startswith(f"{path}: "), "errors name the file first"
    return message


def test_the_contract_example_loads(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, MINIMAL + CONTRACT_WORLD))
    assert mission.world == World(
        obstacles=(
            Cylinder(center=(20.0, 5.0), radius=0.4, bottom=0.0, top=15.0),
            Box(min=(30.0, -10.0, 0.0), max=(32.0, 10.0, 8.0)),
            Sphere(center=(10.0, 0.0, 12.0), radius=1.5),
        ),
        traffic=(
            Traffic(id=101, radius=1.0, path=((0.0, -60.0, 0.0, 15.0), (40.0, 60.0, 0.0, 15.0))),
        ),
    )
    obstacle, outsider = mission.observation.obstacle, mission.observation.outsider
    assert obstacle is not None and outsider is not None
    # The keys given change the class's own defaults, the others stay.
    default_obstacle = DEFAULT_CLASS_RESPONSES["obstacle"]
    assert (obstacle.s_rep, obstacle.s_att, obstacle.range) == (80.0, 0.0, 30.0)
    assert (obstacle.law, obstacle.exponent, obstacle.band) == (
        default_obstacle.law, default_obstacle.exponent, default_obstacle.band,
    )
    assert (outsider.s_rep, outsider.range, outsider.law) == (
        120.0, 60.0, DEFAULT_CLASS_RESPONSES["outsider"].law,
    )


def test_without_a_world_nothing_changes(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, MINIMAL))
    assert mission.world is None
    assert mission.observation.obstacle is None and mission.observation.outsider is None


def test_a_world_draws_both_classes_with_their_defaults(tmp_path: Path) -> None:
    text = MINIMAL + "world:\n  obstacles:\n    - sphere: {center: [50, 0, 10], radius: 1}\n"
    mission = load_mission(write(tmp_path, text))
    assert mission.world is not None and mission.world.traffic == ()
    assert mission.observation.obstacle == DEFAULT_CLASS_RESPONSES["obstacle"]
    assert mission.observation.outsider == DEFAULT_CLASS_RESPONSES["outsider"]
    # A cylinder's bottom is the ground unless given; an empty world is a world.
    text = MINIMAL + "world:\n  obstacles:\n    - cylinder: {center: [5, 5], radius: 1, top: 3}\n"
    world = load_mission(write(tmp_path, text)).world
    assert world is not None and world.obstacles == (Cylinder((5.0, 5.0), 1.0, 0.0, 3.0),)
    assert load_mission(write(tmp_path, MINIMAL + "world: {}\n")).world == World()


def test_every_class_key_and_switching_a_class_off(tmp_path: Path) -> None:
    text = MINIMAL + CONTRACT_WORLD.split("observation:")[0] + """\
observation:
  classes:
    obstacle: {law: area, s_rep: 5, s_att: 1.5, range: null, exponent: 2, band: 0.3,
               blind_spots: vertical, noise_std: 0.1}
    outsider: null
"""
    observation = load_mission(write(tmp_path, text)).observation
    assert observation.obstacle == ClassResponse(
        s_rep=5.0, s_att=1.5, range=None, law="area", exponent=2.0, band=0.3,
        blind_spots="vertical", noise_std=0.1,
    )
    assert observation.outsider is None


def test_groups_inherit_and_override_the_classes(tmp_path: Path) -> None:
    text = MINIMAL + CONTRACT_WORLD + """\
groups:
  - agents: [2]
    observation: {classes: {outsider: {s_rep: 7}}}
"""
    mission = load_mission(write(tmp_path, text))
    swarm, group = mission.observation_for(1), mission.observation_for(2)
    assert group.obstacle == swarm.obstacle
    assert swarm.outsider is not None and group.outsider is not None
    assert (group.outsider.s_rep, group.outsider.range) == (7.0, swarm.outsider.range)


def test_a_still_outsider_of_one_point(tmp_path: Path) -> None:
    text = MINIMAL + "world:\n  traffic:\n    - {id: 9, radius: 2, path: [[5, 1, 2, 3]]}\n"
    world = load_mission(write(tmp_path, text)).world
    assert world is not None
    assert world.traffic == (Traffic(id=9, radius=2.0, path=((5.0, 1.0, 2.0, 3.0),)),)


def test_the_world_is_in_the_settings_hash(tmp_path: Path) -> None:
    plain = load_mission(write(tmp_path, MINIMAL, "a.yaml"))
    world = load_mission(write(tmp_path, MINIMAL + CONTRACT_WORLD, "b.yaml"))
    moved = load_mission(write(tmp_path, MINIMAL + CONTRACT_WORLD.replace("20.0, 5.0", "21.0, 5.0"),
                               "c.yaml"))
    assert len({plain.settings_hash(1), world.settings_hash(1), moved.settings_hash(1)}) == 3


def test_a_mission_without_a_world_keeps_its_hash() -> None:
    # Computed by the code before the world existed (the hash is what agents and the
    # ground station compare).
    shipped = Path(__file__).resolve().parents[2] / "mission"
    assert load_mission(shipped / "demo.yaml").settings_hash(1) == "e1af8ddaab6f"
    assert load_mission(shipped / "shared-goal.yaml").settings_hash(1) == "cc244018c1a5"


def _world(body: str) -> str:
    return MINIMAL + "world:\n" + body


@pytest.mark.parametrize(
    ("text", "field", "problem"),
    [
        (_world("  things: []\n"), "world.things", "unknown key"),
        (_world("  obstacles: {cylinder: {}}\n"), "world.obstacles", "must be a list"),
        (_world("  obstacles: [{cone: {}}]\n"), "world.obstacles[0]", "{cone}"),
        (_world("  obstacles: [{box: {}, sphere: {}}]\n"), "world.obstacles[0]", "one of"),
        (_world("  obstacles: [7]\n"), "world.obstacles[0]", "one of"),
        (
            _world("  obstacles: [{cylinder: {center: [0, 0], radius: -1, top: 3}}]\n"),
            "world.obstacles[0].cylinder.radius", "must be > 0",
        ),
        (
            _world("  obstacles: [{cylinder: {center: [0, 0, 0], radius: 1, top: 3}}]\n"),
            "world.obstacles[0].cylinder.center", "list of 2",
        ),
        (
            _world("  obstacles: [{box: {min: null, max: [1, 1, 1]}}]\n"),
            "world.obstacles[0].box.min", "must be a list of 3 numbers, got nothing (null)",
        ),
        (
            _world("  obstacles: [{cylinder: {center: null, radius: 1, top: 3}}]\n"),
            "world.obstacles[0].cylinder.center", "must be a list of 2 numbers, got nothing",
        ),
        (
            _world("  obstacles: [{cylinder: {center: [0, 0], radius: 1, bottom: 3, top: 3}}]\n"),
            "world.obstacles[0].cylinder.top", "above bottom",
        ),
        (
            _world("  obstacles: [{cylinder: {center: [0, 0], radius: 1}}]\n"),
            "world.obstacles[0].cylinder.top", "is required",
        ),
        (
            _world("  obstacles: [{cylinder: {center: [0, 0], radius: 1, top: 3, hight: 2}}]\n"),
            "world.obstacles[0].cylinder.hight", "unknown key",
        ),
        (
            _world("  obstacles:\n    - sphere: {center: [0, 0, 0], radius: 1}\n"
                   "    - box: {min: [0, 0, 5], max: [1, 1, 4]}\n"),
            "world.obstacles[1].box.min", "must be below max",
        ),
        (
            _world("  obstacles: [{sphere: {center: [0, 0, .inf], radius: 1}}]\n"),
            "world.obstacles[0].sphere.center", "must be finite",
        ),
        (
            _world("  obstacles: [{sphere: {center: [0, 0, 0], radius: 0}}]\n"),
            "world.obstacles[0].sphere.radius", "must be > 0",
        ),
        (
            _world("  traffic: [{id: 3, radius: 1, path: [[0, 0, 0, 0]]}]\n"),
            "world.traffic[0].id", "swarm agent's id",
        ),
        (
            _world("  traffic: [{id: 0, radius: 1, path: [[0, 0, 0, 0]]}]\n"),
            "world.traffic[0].id", "must be >= 1",
        ),
        (
            _world("  traffic:\n    - {id: 10, radius: 1, path: [[0, 0, 0, 0]]}\n"
                   "    - {id: 10, radius: 1, path: [[0, 0, 0, 0]]}\n"),
            "world.traffic[1].id", "two outsiders",
        ),
        (
            _world("  traffic: [{id: 10, radius: -1, path: [[0, 0, 0, 0]]}]\n"),
            "world.traffic[0].radius", "must be > 0",
        ),
        (
            _world("  traffic: [{id: 10, radius: 1, path: []}]\n"),
            "world.traffic[0].path", "one or more",
        ),
        (
            _world("  traffic: [{id: 10, radius: 1, path: [[0, 0, 0]]}]\n"),
            "world.traffic[0].path[0]", "list of 4",
        ),
        (
            _world("  traffic: [{id: 10, radius: 1, path: [[0, 0, 0, 0], [0, 1, 0, 0]]}]\n"),
            "world.traffic[0].path[1]", "rise strictly",
        ),
        (
            _world("  traffic: [{id: 10, radius: 1, path: [[5, 0, 0, 0], [4, 1, 0, 0]]}]\n"),
            "world.traffic[0].path[1]", "rise strictly",
        ),
        (
            _world("  traffic: [{id: 10, radius: 1, path: [[0, 0, 0, 0]], speed: 3}]\n"),
            "world.traffic[0].speed", "unknown key",
        ),
        (
            MINIMAL + "observation: {classes: {tree: {s_rep: 1}}}\n",
            "observation.classes.tree", "unknown class",
        ),
        (
            MINIMAL + "observation: {classes: {obstacle: {law: magic}}}\n",
            "observation.classes.obstacle.law", "unknown law",
        ),
        (
            MINIMAL + "observation: {classes: {obstacle: {s_rep: -2}}}\n",
            "observation.classes.obstacle.s_rep", "must be >= 0",
        ),
        (
            MINIMAL + "observation: {classes: {outsider: {range: 0}}}\n",
            "observation.classes.outsider.range", "must be > 0",
        ),
        (
            MINIMAL + "observation: {classes: {outsider: {blind_spots: left}}}\n",
            "observation.classes.outsider.blind_spots", "must be one of",
        ),
        (
            MINIMAL + "observation: {classes: {obstacle: {band: 2}}}\n",
            "observation.classes.obstacle.band", "must be <=",
        ),
        (
            MINIMAL + "observation: {classes: {obstacle: {gain: 2}}}\n",
            "observation.classes.obstacle.gain", "unknown key",
        ),
    ],
)
def test_bad_worlds_name_the_field(tmp_path: Path, text: str, field: str, problem: str) -> None:
    message = error_of(tmp_path, text)
    assert f": {field}: " in message, message
    assert problem in message, message


def test_the_band_limit_is_a_right_angle() -> None:
    from visswarm_fly.mission.world import MAX_BAND

    assert pytest.approx(math.pi / 2) == MAX_BAND


def test_an_agent_may_not_start_touching_an_obstacle(tmp_path: Path) -> None:
    # The 2x2 grid of 6 m about (0, 0, 10): agent 4 at (3, 3, 10).
    text = _world(
        "  obstacles:\n    - sphere: {center: [50, 0, 10], radius: 1}\n"
        "    - cylinder: {center: [3.0, 3.8], radius: 0.4, top: 20}\n"
    )
    message = error_of(tmp_path, text)
    assert ": world.obstacles[1]: agent 4 starts within its radius (0.5 m)" in message
    assert "0.40 m from the surface" in message
    load_mission(write(tmp_path, text.replace("3.8]", "3.95]")))  # 0.55 m: clear


def test_a_jittered_start_touching_an_obstacle_is_refused(tmp_path: Path) -> None:
    from visswarm_fly.mission.physical import jittered_starts
    from visswarm_fly.sim.runner import Simulation

    text = MINIMAL.replace("spacing: 6.0}", "spacing: 6.0}\n    jitter: 1.0") + (
        "world:\n  obstacles:\n    - cylinder: {center: [3.0, 4.3], radius: 0.6, top: 20}\n"
    )
    mission = load_mission(write(tmp_path, text))  # 1.3 m from agent 4 as written: fine
    for seed in range(50):  # a seed whose jitter puts agent 4 against the pole
        seeded = dataclasses.replace(mission, sim=dataclasses.replace(mission.sim, seed=seed))
        starts = jittered_starts(seeded, np.random.default_rng(seed))
        if np.hypot(starts[3, 0] - 3.0, starts[3, 1] - 4.3) - 0.6 <= 0.5:
            break
    else:
        pytest.fail("no seed found")
    refusal = r"swarm\.start\.jitter .*agent 4 .*world\.obstacles\[0\]"
    with pytest.raises(MissionError, match=refusal):
        Simulation(seeded, tmp_path / "run")
