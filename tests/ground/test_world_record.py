"""The flight record's world (`ground.world_record`, the station's summary and metrics).

Obstacles: distances from the agents' poses moved to one instant, contact onsets per agent
and obstacle. Outsiders: the agents' reported distances (`Status.outsiders`), the least of
any agent in the air, contact onsets per agent and outsider, the per-outsider entry, the
log's first line. The station's run directory: with a world the keys and columns, without
one none of them.
"""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest

from tests.ground.quiet_link import QuietLink
from visswarm_fly.core.obstacles import Box, Cylinder, Traffic, World
from visswarm_fly.fadar.messages import OutsiderSeen, Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.ground.station import MissionStation, StationOptions
from visswarm_fly.ground.world_record import WorldRecord, outsiders_now
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.rundir.layout import METRICS_COLUMNS, WORLD_METRICS_COLUMNS

WALL = 1_700_000_000.0  # unix s: "now" of every measure
POLE = Cylinder(center=(10.0, 0.0), radius=1.0, bottom=0.0, top=20.0)
WALL_BOX = Box(min=(30.0, -5.0, 0.0), max=(32.0, 5.0, 8.0))
TRAFFIC = (Traffic(101, 2.0, ((0.0, -50.0, 0.0, 10.0), (50.0, 50.0, 0.0, 10.0))),)
WORLD_KEYS = {"closest_obstacle", "closest_outsider", "contacts", "outsiders"}


def pose(agent: int, position: tuple[float, float, float], velocity: tuple[float, float, float]
         = (0.0, 0.0, 0.0), age: float = 0.0) -> Neighbour:
    """A pose of `agent` taken `age` s before WALL (the sender's clock)."""
    return Neighbour(agent, 1, position, velocity, WALL - age, 0.0, 6, "swarm")


def status(agent: int, seen: tuple[tuple[int, float], ...], state: str = "swarm") -> Status:
    """`agent`'s status reporting outsiders (id, distance m), each at (id, 0, 10)."""
    flying = state != "idle"
    outsiders = tuple(OutsiderSeen(i, (float(i), 0.0, 10.0), d) for i, d in seen)
    return Status(id=agent, seq=1, stamp=WALL, state=state, in_air=flying, armed=flying,
                  outsiders=outsiders)


def test_obstacles_are_measured_at_one_instant_with_contact_onsets() -> None:
    record = WorldRecord(World(obstacles=(POLE, WALL_BOX)), (1, 2, 3), radius=0.5)
    record.warm_up()
    assert record.contacts == 0
    # agent 1 at x 5 moving east at 1 m/s, its pose 0.5 s old: at x 5.5, 3.5 m from the pole
    poses = [pose(1, (5.0, 0.0, 10.0), (1.0, 0.0, 0.0), age=0.5), pose(2, (20.0, 0.0, 4.0))]
    obstacle, outsider, contacts = record.measure(poses, WALL, {})
    assert obstacle == pytest.approx(3.5, abs=1e-9)
    assert math.isnan(outsider) and contacts == 0
    # within its radius of the pole: one onset, however long it lasts
    for x in (8.6, 8.7, 5.0, 8.6):
        obstacle, _, contacts = record.measure([pose(1, (x, 0.0, 10.0))], WALL, {})
    assert contacts == 2 and obstacle == pytest.approx(0.4, abs=1e-9)
    # agent 2 inside the box: negative, and a contact of its own
    obstacle, _, contacts = record.measure([pose(2, (31.0, 0.0, 4.0))], WALL, {})
    assert obstacle == pytest.approx(-1.0, abs=1e-9) and contacts == 3
    # nobody in the air: nothing measured (nan), the least and the count stay
    obstacle, _, contacts = record.measure([], WALL, {})
    assert math.isnan(obstacle) and contacts == 3
    summary = record.summary()
    assert summary == {"closest_obstacle": -1.0, "closest_outsider": None, "contacts": 3,
                       "outsiders": {}}


def test_outsiders_as_the_agents_report_them() -> None:
    record = WorldRecord(World(traffic=TRAFFIC), (1, 2, 3), radius=0.5)
    # before the mission's start: logged once, not counted
    lines = record.status(status(1, ((101, 30.0),)), recording=False)
    assert lines == ["outsider 101 first reported by agent 1: at (101.0, 0.0, 10.0), "
                     "30.0 m from it"]
    assert record.status(status(1, ((101, 29.0),)), recording=False) == []
    assert record.summary()["closest_outsider"] is None
    # in the mission: the least of any agent in the air; 102 (not in the mission) is new
    assert record.status(status(1, ((101, 5.0),)), recording=True) == []
    lines = record.status(status(2, ((101, 3.0), (102, 0.4))), recording=True)
    assert lines == ["outsider 102 first reported by agent 2: at (102.0, 0.0, 10.0), "
                     "0.4 m from it"]
    assert record.contacts == 1  # 102 within agent 2's radius
    record.status(status(2, ((102, 0.3),)), recording=True)  # still touching: no new onset
    record.status(status(2, ((102, 2.0),)), recording=True)
    record.status(status(2, ((102, 0.2),)), recording=True)  # touches again
    assert record.contacts == 2
    # an agent on the ground is not measured (as in the simulator)
    record.status(status(3, ((101, -1.0),), state="idle"), recording=True)
    assert record.contacts == 2
    summary = record.summary()
    assert summary["closest_outsider"] == 0.2 and summary["closest_obstacle"] is None
    assert summary["outsiders"] == {"101": {"closest": 3.0, "seen_by": [1, 2]},
                                    "102": {"closest": 0.2, "seen_by": [2]}}
    # this tick's column: the least of the fresh statuses of agents in the air
    statuses: dict[int, Status | None] = {
        1: status(1, ((101, 4.0),)), 2: status(2, ((101, 6.0), (102, 2.5))),
        3: status(3, ((101, 0.1),), state="idle"), 4: None,
    }
    obstacle, outsider, contacts = record.measure([], WALL, statuses)
    assert math.isnan(obstacle) and outsider == 2.5 and contacts == 2


def test_each_outsider_once_from_its_nearest_report() -> None:
    statuses: dict[int, Status | None] = {
        1: status(1, ((101, 4.0), (102, 9.0))), 2: status(2, ((101, 3.0),)), 3: None,
    }
    now = outsiders_now(statuses, {101: 2.0})
    assert [(o.id, o.distance, o.agent, o.radius) for o in now] == [
        (101, 3.0, 2, 2.0), (102, 9.0, 1, 1.0),  # 102 not in the mission: the agent's default
    ]
    assert now[0].position == (101.0, 0.0, 10.0)


# --------------------------------------------------------------------------- the station

BASE: dict[str, Any] = {
    "name": "w",
    "swarm": {"agents": 2, "radius": 0.5, "start": {"positions": [[0, 0, 10], [6, 0, 10]]}},
}


def _station(tmp_path: Path, world: dict[str, Any] | None) -> MissionStation:
    data = BASE | ({"world": world} if world is not None else {})
    mission = parse_mission(data, "w.yaml")
    options = StationOptions(out_dir=tmp_path / "run")
    link = cast(Any, QuietLink(WALL))
    station = MissionStation(mission, "name: w\n", link, options, lambda _: None)
    station.hurry = True  # no plots
    return station


def test_without_a_world_the_run_directory_has_no_world_key_or_column(tmp_path: Path) -> None:
    station = _station(tmp_path, None)
    assert station.world is None
    assert asyncio.run(station._finish()) == 0  # nobody took off: closes the run directory
    written = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert not WORLD_KEYS & set(written)
    header = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0]
    assert header == ",".join(METRICS_COLUMNS)


def test_with_a_world_the_summary_and_metrics_have_its_keys(tmp_path: Path) -> None:
    world = {
        "obstacles": [{"cylinder": {"center": [3.0, 8.0], "radius": 0.5, "top": 20.0}}],
        "traffic": [{"id": 101, "radius": 1.0, "path": [[0.0, -50.0, 0.0, 10.0]]}],
    }
    station = _station(tmp_path, world)
    assert station.world is not None
    station.world.status(status(1, ((101, 7.5),)), recording=True)
    asyncio.run(station._finish())
    written = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert {k: written[k] for k in WORLD_KEYS} == {
        "closest_obstacle": None, "closest_outsider": 7.5, "contacts": 0,
        "outsiders": {"101": {"closest": 7.5, "seen_by": [1]}},
    }
    header = (tmp_path / "run" / "metrics.csv").read_text().splitlines()[0]
    assert header == ",".join(METRICS_COLUMNS + WORLD_METRICS_COLUMNS)


# --------------------------------------------------------------------------- a flight


@pytest.mark.timeout(600)
def test_a_rehearsed_flight_records_the_world(tmp_path: Path) -> None:
    """The fault mission (3 agents to a shared target 12 m north) with a pole west of the
    row and a still outsider 28 m north of the target, rehearsed through the whole stack
    (the stub's ADS-B reports, the agents' statuses, this station): the record's distances
    agree with the trajectory's own, and nobody touches anything."""
    from tests.rehearsal.flight import RehearsedFlight, fault_mission
    from visswarm_fly.rundir.layout import TRAJECTORY_COLUMNS
    from visswarm_fly.rundir.reading import read_table

    mission = fault_mission(3, "world")
    pole, outsider = (-6.0, 6.0, 0.3), (6.0, 40.0, 5.0, 1.0)  # x, y, r; x, y, z, r
    mission["world"] = {
        "obstacles": [{"cylinder": {"center": list(pole[:2]), "radius": pole[2], "top": 20.0}}],
        "traffic": [{"id": 101, "radius": outsider[3], "path": [[0.0, *outsider[:3]]]}],
    }
    flight = RehearsedFlight(tmp_path / "run", mission)
    summary = flight.run()
    flight.assert_safe()
    rows = read_table(tmp_path / "run" / "trajectory.csv", TRAJECTORY_COLUMNS)
    p = rows[:, 2:5]
    to_pole = np.hypot(p[:, 0] - pole[0], p[:, 1] - pole[1]) - pole[2]
    to_outsider = np.linalg.norm(p - np.array(outsider[:3]), axis=1) - outsider[3]
    # at one instant vs. as each pose arrived (and, for the outsider, as the agents draw it
    # from 2 Hz reports): a few tenths of a metre at these speeds (2 m/s at most)
    assert summary["closest_obstacle"] == pytest.approx(float(to_pole.min()), abs=0.5)
    assert summary["closest_outsider"] == pytest.approx(float(to_outsider.min()), abs=1.0)
    assert summary["contacts"] == 0
    assert summary["outsiders"] == {
        "101": {"closest": summary["closest_outsider"], "seen_by": [1, 2, 3]}
    }
    metrics = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert metrics[0].endswith(",closest_obstacle,closest_outsider,contacts")
    column = np.array([float(r.split(",")[-2]) for r in metrics[1:]])
    assert np.nanmin(column) >= summary["closest_outsider"] - 1e-4
    log = flight.ground_log()
    assert log.count("outsider 101 first reported by agent") == 1, log
