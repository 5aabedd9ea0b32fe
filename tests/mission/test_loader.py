# Over 400 lines: the loader's cases share one minimal mission and its helpers.
"""The mission loader: the contract's example, defaults, one-line errors, groups, settings hash."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from visswarm_fly.core.params import (
    AltitudeBandConfig,
    ControllerConfig,
    ObservationConfig,
    PIDGains,
    SpeedConfig,
    WallsConfig,
)
from visswarm_fly.errors import InputError
from visswarm_fly.mission.loader import MissionError, load_mission, parse_mission, replace_sim
from visswarm_fly.mission.schema import (
    After,
    At,
    FlightConfig,
    LandAction,
    Origin,
    ReleaseAction,
    SimConfig,
    SpeedAction,
    SwarmAction,
    TakeoffAction,
    TargetAction,
    Until,
)

MISSIONS = Path(__file__).resolve().parents[2] / "mission"

# The documented example of a mission file, verbatim.
CONTRACT_EXAMPLE = """\
name: shared-goal
swarm:
  agents: 25                      # ids 1..N; an id is the vehicle's MAVLink system id
  radius: 0.5                     # sphere radius drawn for every agent, m
  start:                          # simulator start / where flight puts agents before the swarm starts
    grid: {shape: [5, 5, 1], spacing: 6.0, center: [0.0, 0.0, 10.0]}
    # ids run along x first, then y, then z; the grid is centred on `center`
    # or: positions: [[x, y, z], ...]   (local ENU, m; id k is the k-th row)
    jitter: 0.0                   # uniform random offset per axis, m
origin: {lat: 50.0764, lon: 14.4180, alt: 300.0}   # flight only: geodetic origin of local ENU
observation:
  resolution: [181, 360]          # [h, w]
  range: null                     # m, or null for unlimited
  blind_spots: none               # none | vertical | uvdar
  noise_std: 0.0                  # m, per axis
  heading_rate: 0.0               # rad/s
controller:
  response: spherical             # spherical | planar
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
  turning: null                   # K, or null (off)
  target: {kp: 0.2, ki: 0.0, kd: 0.9, max: 0.5}
  speed: null                     # {target: 2.0, kp: 0.9, ki: 0.1, kd: 0.5, max: 0.5}
  altitude_band: null             # {min: 5.0, max: 30.0, kp: 0.7, ki: 0.05, kd: 1.3, max: 5.0}
  walls: null                     # {min: [x, y, z], max: [x, y, z], reach: 15.0, gain: 3.0}
sim:
  duration: 120.0                 # s
  physics_hz: 120
  control_hz: 30
  max_speed: 5.0                  # m/s
  max_accel: 5.0                  # m/s^2
  seed: 0
steps:                            # in order; each waits for its trigger, then acts
  - at: 0.0                       # trigger: mission time, s
    target: {agents: all, position: [60.0, 0.0, 10.0]}
  - until: {com_within: 0.5, speed_below: 0.5, timeout: 120.0}   # trigger: swarm state
    target: {agents: all, position: [0.0, 0.0, 10.0]}
  - after: 10.0                   # trigger: seconds after the previous step fired
    release: {agents: [5, 6, 7]}  # drop their target: they become followers
  - at: 300.0
    land: {agents: all}
"""  # noqa: E501 - verbatim from the documented example

MINIMAL = """\
swarm:
  agents: 4
  start:
    grid: {shape: [2, 2, 1], spacing: 6.0}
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


# --------------------------------------------------------------------------- good files


def test_the_contract_example_loads_with_every_default(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, CONTRACT_EXAMPLE))
    assert mission.name == "shared-goal"
    assert mission.swarm.agents == 25 and mission.swarm.radius == 0.5
    assert mission.agent_ids == tuple(range(1, 26))
    assert mission.origin == Origin()
    assert mission.observation == ObservationConfig()
    assert mission.controller == ControllerConfig()
    assert mission.sim == SimConfig()
    assert mission.flight == FlightConfig()
    assert mission.groups == ()
    # Grid ids run along x first, then y, centred on `center`.
    assert mission.swarm.start_positions[0] == (-12.0, -12.0, 10.0)
    assert mission.swarm.start_positions[1] == (-6.0, -12.0, 10.0)
    assert mission.swarm.start_positions[5] == (-12.0, -6.0, 10.0)
    assert mission.swarm.start_positions[24] == (12.0, 12.0, 10.0)
    triggers = [step.trigger for step in mission.steps]
    assert triggers == [At(0.0), Until(0.5, 0.5, 120.0), After(10.0), At(300.0)]
    actions = [step.action for step in mission.steps]
    assert actions[0] == TargetAction(agents=mission.agent_ids, position=(60.0, 0.0, 10.0))
    assert actions[2] == ReleaseAction(agents=(5, 6, 7))
    assert actions[3] == LandAction(agents=mission.agent_ids)


def test_every_key_left_out_takes_the_contract_default(tmp_path: Path) -> None:
    full = load_mission(write(tmp_path, CONTRACT_EXAMPLE, "full.yaml"))
    minimal = load_mission(write(tmp_path, MINIMAL, "minimal.yaml"))
    assert minimal.name == "minimal"  # the file's stem when `name` is left out
    for section in ("origin", "observation", "controller", "sim", "flight"):
        assert getattr(minimal, section) == getattr(full, section), section
    assert minimal.swarm.radius == 0.5 and minimal.swarm.jitter == 0.0
    assert minimal.swarm.start_positions[0] == (-3.0, -3.0, 10.0)  # default centre z = 10
    assert minimal.steps == ()


def test_optional_controller_parts_fill_their_defaults(tmp_path: Path) -> None:
    text = MINIMAL + (
        "controller:\n"
        "  turning: 0.5\n"
        "  speed: {target: 1.5}\n"
        "  altitude_band: {min: 2.0}\n"
        "  walls: {min: [-50, -50, 0], max: [50, 50, 40]}\n"
        "  target: {kp: 0.3}\n"
    )
    c = load_mission(write(tmp_path, text)).controller
    assert c.turning == 0.5
    assert c.speed == SpeedConfig(target=1.5)
    assert c.altitude_band == AltitudeBandConfig(min=2.0)
    assert c.walls == WallsConfig(min=(-50.0, -50.0, 0.0), max=(50.0, 50.0, 40.0))
    assert c.target == PIDGains(kp=0.3, ki=0.0, kd=0.9, max=0.5)


def test_explicit_positions_and_every_action(tmp_path: Path) -> None:
    text = """\
swarm:
  agents: 2
  start: {positions: [[0, 0, 0], [6, 0, 0]], jitter: 0.1}
steps:
  - at: 0
    takeoff: {agents: all, altitude: 10}
  - after: 5
    swarm: {agents: [1], state: on}
  - after: 1
    speed: {agents: [2], state: off, target: 1.0}
  - after: 1
    target: {agents: [1, 2], direction: [0, 3, 4]}
"""
    mission = load_mission(write(tmp_path, text))
    assert mission.swarm.start_positions == ((0.0, 0.0, 0.0), (6.0, 0.0, 0.0))
    assert mission.swarm.jitter == 0.1
    actions = [step.action for step in mission.steps]
    assert actions[0] == TakeoffAction(agents=(1, 2), altitude=10.0)
    assert actions[1] == SwarmAction(agents=(1,), on=True)
    assert actions[2] == SpeedAction(agents=(2,), on=False, target=1.0)
    assert actions[3] == TargetAction(agents=(1, 2), direction=(0.0, 0.6, 0.8))  # normalised


@pytest.mark.parametrize("path", sorted(MISSIONS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_mission_loads(path: Path) -> None:
    mission = load_mission(path)
    assert mission.swarm.agents >= 1


# --------------------------------------------------------------------------- bad files


@pytest.mark.parametrize(
    ("extra", "field", "problem"),
    [
        ("color: red\n", "color", "unknown key"),
        ("controller: {s_rpe: 80}\n", "controller.s_rpe", "unknown key"),
        ("controller: {target: {kp: 1, kq: 2}}\n", "controller.target.kq", "unknown key"),
        ("controller: {s_rep: fast}\n", "controller.s_rep", "must be a number"),
        ("controller: {s_rep: -1}\n", "controller.s_rep", "must be >= 0"),
        ("controller: {s_rep: .nan}\n", "controller.s_rep", "must be finite"),
        ("controller: {s_rep: true}\n", "controller.s_rep", "must be a number"),
        ("controller: {response: cubic}\n", "controller.response", "must be one of"),
        ("controller: {turning: 1.5}\n", "controller.turning", "must be <= 1"),
        (
            "controller: {altitude_band: {min: 30, max: 5}}\n",
            "controller.altitude_band.min",
            "above max",
        ),
        (
            "controller: {walls: {min: [0, 0, 0], max: [1, 1]}}\n",
            "controller.walls.max",
            "list of 3",
        ),
        ("observation: {resolution: [181]}\n", "observation.resolution", "[h, w]"),
        ("observation: {resolution: [2, 360]}\n", "observation.resolution", "at least"),
        ("observation: {blind_spots: left}\n", "observation.blind_spots", "must be one of"),
        ("observation: {noise_std: -0.1}\n", "observation.noise_std", "must be >= 0"),
        ("observation: {range: 0}\n", "observation.range", "must be > 0"),
        ("sim: {control_hz: 7}\n", "sim.control_hz", "must divide"),
        ("sim: {seed: 1.5}\n", "sim.seed", "whole number"),
        ("sim: [1, 2]\n", "sim", "must be a mapping"),
        ("origin: {lat: 91}\n", "origin.lat", "must be <= 90"),
        ("flight: {ground_land_after: 1}\n", "flight.ground_land_after", "ground_hold_after"),
    ],
)
def test_bad_values_name_the_field(tmp_path: Path, extra: str, field: str, problem: str) -> None:
    message = error_of(tmp_path, MINIMAL + extra)
    assert f": {field}: " in message
    assert problem in message


def test_duplicate_keys_are_errors(tmp_path: Path) -> None:
    message = error_of(tmp_path, MINIMAL + "controller:\n  s_rep: 80\n  s_rep: 90\n")
    assert "duplicate key 's_rep'" in message
    assert "line 7" in message


def test_not_yaml_at_all(tmp_path: Path) -> None:
    assert "not valid YAML" in error_of(tmp_path, "swarm: {agents: [1, 2\n")


def test_missing_file_is_a_mission_error(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match="cannot read"):
        load_mission(tmp_path / "nope.yaml")
    assert issubclass(MissionError, InputError)  # the CLI turns it into exit status 2


@pytest.mark.parametrize(
    ("swarm", "field", "problem"),
    [
        (
            "  agents: 24\n  start: {grid: {shape: [5, 5, 1], spacing: 6}}\n",
            "swarm.start.grid.shape",
            "24 agents",
        ),
        (
            "  agents: 4\n  start: {grid: {shape: [2, 2], spacing: 6}}\n",
            "swarm.start.grid.shape",
            "[nx, ny, nz]",
        ),
        (
            "  agents: 4\n  start: {grid: {shape: [2, 2, 1], spacing: 0}}\n",
            "swarm.start.grid.spacing",
            "> 0",
        ),
        ("  agents: 2\n  start: {positions: [[0, 0, 0]]}\n", "swarm.start.positions", "list of 2"),
        ("  agents: 1\n  start: {positions: [[0, 0]]}\n", "swarm.start.positions[0]", "list of 3"),
        ("  agents: 0\n  start: {positions: []}\n", "swarm.agents", ">= 1"),
        ("  start: {positions: []}\n", "swarm.agents", "is required"),
        ("  agents: 1\n", "swarm.start", "is required"),
    ],
)
def test_bad_swarm_sections(tmp_path: Path, swarm: str, field: str, problem: str) -> None:
    message = error_of(tmp_path, "swarm:\n" + swarm)
    assert f": {field}: " in message
    assert problem in message


@pytest.mark.parametrize(
    ("step", "field", "problem"),
    [
        ("{at: 0, land: {agents: [0]}}", "steps[0].land.agents", "ids run from 1 to 4"),
        ("{at: 0, land: {agents: [5]}}", "steps[0].land.agents", "ids run from 1 to 4"),
        ("{at: 0, land: {agents: [1, 1]}}", "steps[0].land.agents", "listed twice"),
        ("{at: 0, land: {agents: some}}", "steps[0].land.agents", "'all' or a list"),
        ("{at: 0, land: {agents: []}}", "steps[0].land.agents", "'all' or a list"),
        ("{land: {agents: all}}", "steps[0]", "exactly one trigger"),
        ("{at: 0, after: 1, land: {agents: all}}", "steps[0]", "exactly one trigger"),
        ("{at: -1, land: {agents: all}}", "steps[0].at", ">= 0"),
        ("{until: {}, land: {agents: all}}", "steps[0].until", "at least one of"),
        ("{until: {soon: 1}, land: {agents: all}}", "steps[0].until.soon", "unknown key"),
        ("{at: 0}", "steps[0]", "exactly one action"),
        (
            "{at: 0, target: {agents: all}}",
            "steps[0].target",
            "exactly one of position or direction",
        ),
        (
            "{at: 0, target: {agents: all, direction: [0, 0, 0]}}",
            "steps[0].target.direction",
            "zero vector",
        ),
        ("{at: 0, speed: {agents: all, state: maybe}}", "steps[0].speed.state", "on/off"),
        ("{at: 0, speed: {agents: all, on: true}}", "steps[0].speed", "is not a name"),
        ("{at: 0, takeoff: {agents: all}}", "steps[0].takeoff.altitude", "is required"),
    ],
)
def test_bad_steps(tmp_path: Path, step: str, field: str, problem: str) -> None:
    message = error_of(tmp_path, MINIMAL + f"steps:\n  - {step}\n")
    assert f": {field}: " in message
    assert problem in message


def test_a_bare_on_key_says_to_quote_it(tmp_path: Path) -> None:
    message = error_of(
        tmp_path, MINIMAL + "steps:\n  - at: 0\n    swarm:\n      agents: all\n      on: true\n"
    )
    assert "steps[0].swarm" in message and "quote it" in message


# --------------------------------------------------------------------------- groups and hash


GROUPS = (
    MINIMAL
    + """\
controller: {s_att: 3.0}
groups:
  - agents: [2, 3]
    controller: {drag: 0.55, target: {max: 4.0}}
    observation: {heading_rate: 0.5}
    sim: {max_accel: 3.0}
"""
)


def test_groups_override_only_their_agents_on_top_of_the_swarm_settings(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path, GROUPS))
    base = mission.controller
    assert base.s_att == 3.0 and base.drag == 0.05
    for agent in (1, 4):
        assert mission.controller_for(agent) == base
        assert mission.observation_for(agent) == mission.observation
        assert mission.sim_for(agent) == mission.sim
    grouped = mission.controller_for(2)
    assert grouped == dataclasses.replace(
        base, drag=0.55, target=dataclasses.replace(base.target, max=4.0)
    )
    assert grouped.s_att == 3.0  # inherited from the swarm's controller, not the default
    assert mission.observation_for(3).heading_rate == 0.5
    assert mission.sim_for(3).max_accel == 3.0 and mission.sim_for(3).duration == 120.0


def test_an_agent_in_two_groups_is_an_error(tmp_path: Path) -> None:
    text = MINIMAL + "groups:\n  - agents: [1, 2]\n  - agents: [2]\n"
    message = error_of(tmp_path, text)
    assert "groups[1].agents" in message and "id 2 is in two groups" in message


def test_settings_hash_is_stable_and_sensitive(tmp_path: Path) -> None:
    first = load_mission(write(tmp_path, GROUPS, "a.yaml"))
    again = load_mission(write(tmp_path, GROUPS, "b.yaml"))
    assert first.settings_hash(1) == again.settings_hash(1)  # same settings, another file
    assert len(first.settings_hash(1)) == 12
    assert first.settings_hash(1) == first.settings_hash(4)
    assert first.settings_hash(1) != first.settings_hash(2)  # the group flies differently
    changed = load_mission(write(tmp_path, GROUPS.replace("s_att: 3.0", "s_att: 3.1"), "c.yaml"))
    assert changed.settings_hash(1) != first.settings_hash(1)
    noisy = load_mission(write(tmp_path, GROUPS + "observation: {noise_std: 0.1}\n", "d.yaml"))
    assert noisy.settings_hash(1) != first.settings_hash(1)
    # The simulator's timing is not a flight setting: it leaves the hash alone.
    faster = load_mission(write(tmp_path, GROUPS + "sim: {duration: 10}\n", "e.yaml"))
    assert faster.settings_hash(1) == first.settings_hash(1)


def test_replace_sim_changes_the_swarm_and_every_group(tmp_path: Path) -> None:
    mission = replace_sim(load_mission(write(tmp_path, GROUPS)), duration=5.0, seed=9)
    for agent in (1, 2):
        assert mission.sim_for(agent).duration == 5.0
        assert mission.sim_for(agent).seed == 9
    assert mission.sim_for(2).max_accel == 3.0  # the group's own change is kept


def test_parse_mission_takes_parsed_data() -> None:
    mission = parse_mission({"swarm": {"agents": 1, "start": {"positions": [[0, 0, 5]]}}})
    assert mission.name == "mission"
    assert mission.swarm.start_positions == ((0.0, 0.0, 5.0),)
    with pytest.raises(MissionError, match=r"^<mission>: \(top level\): must be a mapping"):
        parse_mission([1, 2])
    assert math.isclose(mission.controller.s_vis, 1.5)


# --------------------------------------------------------------------------- flight


def test_flight_settings_and_geofences(tmp_path: Path) -> None:
    box = load_mission(
        write(
            tmp_path,
            MINIMAL
            + "flight:\n  max_accel: 2.0\n  geofence: {min: [-9, -9, 0], max: [9, 9, 20]}\n",
        )
    ).flight
    assert box.max_accel == 2.0 and box.max_speed == FlightConfig().max_speed
    assert box.geofence is not None
    assert box.geofence.contains((0.0, 0.0, 10.0)) and not box.geofence.contains((0.0, 10.0, 10.0))
    cylinder = load_mission(
        write(tmp_path, MINIMAL + "flight: {geofence: {center: [5, 0], radius: 10, ceiling: 30}}\n")
    ).flight.geofence
    assert cylinder is not None
    assert cylinder.contains((14.0, 0.0, 0.0)) and not cylinder.contains((16.0, 0.0, 0.0))
    assert not cylinder.contains((5.0, 0.0, 31.0)) and not cylinder.contains((5.0, 0.0, -2.0))


@pytest.mark.parametrize(
    ("fence", "field", "problem"),
    [
        ("{radius: 10, ceiling: 30, min: [0, 0, 0]}", "flight.geofence.radius", "not both"),
        ("{radius: 10}", "flight.geofence.ceiling", "is required"),
        ("{radius: 10, ceiling: 3, floor: 5}", "flight.geofence.ceiling", "above floor"),
        ("{min: [0, 0, 0], max: [1, 1, 0]}", "flight.geofence.min", "must be below max"),
        ("{min: [0, 0, 0]}", "flight.geofence.max", "is required"),
    ],
)
def test_bad_geofences(tmp_path: Path, fence: str, field: str, problem: str) -> None:
    message = error_of(tmp_path, MINIMAL + f"flight: {{geofence: {fence}}}\n")
    assert f": {field}: " in message
    assert problem in message
