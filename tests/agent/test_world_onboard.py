"""The agent draws the world on board: obstacles and outsiders in its picture (SwarmStep
with a mission `world` is the simulator's WorldController with N = 1), outsiders heard
over ADS-B drawn by the control loop, logged and reported in its status."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import yaml

from visswarm_fly.agent.clock import SwarmClock
from visswarm_fly.agent.control_loop import ControlLoop
from visswarm_fly.agent.outsiders import Outsider
from visswarm_fly.agent.publishing import build_status, run_summary
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.agent.vehicle_authority import VehicleAuthority
from visswarm_fly.core.obstacles import obstacle_arrays, traffic_at
from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.core.world import WorldController
from visswarm_fly.decisions.lifecycle import Lifecycle, State
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import OutsiderSeen, encode_status
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.mission.schema import Mission

WORLD = {
    "obstacles": [{"cylinder": {"center": [8.0, 1.0], "radius": 0.4, "top": 20.0}},
                  {"box": {"min": [-6.0, 6.0, 0.0], "max": [-2.0, 9.0, 12.0]}}],
    "traffic": [{"id": 101, "radius": 2.0, "path": [[0.0, -20.0, 0.0, 10.0],
                                                     [20.0, 20.0, 0.0, 10.0]]}],
}


def mission(world: dict[str, Any] | None = WORLD, **extra: Any) -> Mission:
    data: dict[str, Any] = {
        "name": "t",
        "swarm": {"agents": 3, "start": {"positions": [[0, 0, 10], [6, 0, 10], [0, -6, 10]]}},
        "observation": {"noise_std": 0.05,
                        "classes": {"outsider": {"noise_std": 0.1, "range": 40.0}}},
        **extra,
    }
    if world is None:
        data["observation"] = {"noise_std": 0.05}
    else:
        data["world"] = world
    return parse_mission(data, "t.yaml")


def test_a_swarm_step_with_a_world_is_the_simulators_world_controller_bit_for_bit() -> None:
    m = mission()
    assert m.world is not None
    step = SwarmStep(m, 1, seed=7)
    assert isinstance(step.controller, WorldController) and step.sees_world
    sim = WorldController(m.controller_for(1), m.observation_for(1), 1, m.flight.max_accel,
                          np.random.default_rng(7), obstacle_arrays(m.world.obstacles))
    step.start()
    step.set_target((20.0, 4.0, 10.0))
    sim.set_active(None, False)
    sim.set_active(None, True)
    sim.release(None)
    sim.set_target(None, (20.0, 4.0, 10.0))
    p, v = np.array([0.0, 0.0, 10.0]), np.zeros(3)
    peers = np.array([[6.0, 0.0, 10.0], [0.0, -6.0, 10.0]])
    drawn = 0
    for k in range(90):  # 3 s at 30 Hz, the outsider crossing ahead
        t = k / 30.0 + 8.0
        traffic = traffic_at(m.world.traffic, t)
        step.set_outsiders(traffic)
        sim.outsiders = traffic
        a = step.step(p, v, 0.1 * k, peers, 1 / 30)
        b = sim.step(p[None], v[None], np.array([0.1 * k]), peers, np.array([0, 2]), 1 / 30)
        np.testing.assert_array_equal(a, b[0])
        drawn += len(traffic.radii)
        v = v + a / 30.0
        p = p + v / 30.0
    assert drawn == 90 and np.linalg.norm(p - [0.0, 0.0, 10.0]) > 0.01  # it moved


def test_without_a_world_the_swarm_step_is_the_plain_controller() -> None:
    step = SwarmStep(mission(world=None), 1)
    assert type(step.controller) is SwarmController and not step.sees_world
    step.set_outsiders(traffic_at(mission().world.traffic, 5.0))  # type: ignore[union-attr]
    step.start()
    a = step.step(np.array([0.0, 0.0, 10.0]), np.zeros(3), 0.0, np.zeros((0, 3)), 1 / 30)
    assert np.all(np.isfinite(a))


# ------------------------------------------------------------------ the control loop


class FakeVehicle:
    """An autopilot port that gives the test's snapshot and takes setpoints."""

    def __init__(self) -> None:
        self.authority = VehicleAuthority()
        self.s = VehicleSnapshot()
        self.accels: list[np.ndarray] = []

    def snapshot(self) -> VehicleSnapshot:
        return self.s

    def command_acceleration(self, accel: np.ndarray, heading_rate: float) -> None:
        self.accels.append(accel)


HERE = np.array([0.0, 0.0, 10.0])


def swarming_loop(m: Mission, log_dir: Path | None) -> tuple[ControlLoop, FakeVehicle]:
    vehicle = FakeVehicle()
    table = NeighbourTable(m.origin, m.agent_ids, own_id=1)
    channel = SimpleNamespace(dropped={}, last_heard=None)
    loop = ControlLoop(1, m, Lifecycle(State.SWARM), vehicle, table, None, channel,  # type: ignore[arg-type]
                       None, RunLog(log_dir, 1), 30.0, SwarmClock("host"))  # type: ignore[arg-type]
    vehicle.authority.loop_takes_stream()
    vehicle.authority.loop_commands()
    loop.runner.swarm.start()
    return loop, vehicle


def outsider(x: float, stamp: float, oid: int = 101) -> Outsider:
    return Outsider(oid, (x, 0.0, 10.0), (-2.0, 0.0, 0.0), stamp=stamp, received=stamp)


def events(log_dir: Path) -> list[dict[str, Any]]:
    (path,) = log_dir.glob("agent-1-*.jsonl")
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_the_loop_draws_an_outsider_logs_it_once_and_reports_it(tmp_path: Path) -> None:
    m = mission()
    loop, vehicle = swarming_loop(m, tmp_path)
    base = SwarmStep(m, 1)  # the same agent without the outsider: the picture differs
    base.start()
    now = 100.0
    for k in range(6):  # heard over ADS-B, its report 0.5 s old: drawn 1 m further west
        now = 100.0 + k / 30.0
        vehicle.s = VehicleSnapshot(position=HERE, outsiders=(outsider(9.0, now - 0.5),))
        loop._fly(vehicle.s, now)
    assert len(vehicle.accels) == 6
    alone = base.step(HERE, np.zeros(3), 0.0, np.zeros((0, 3)), 1 / 30)
    assert not np.array_equal(vehicle.accels[0], alone)
    # 2 m sphere at (8, 0, 10): 6 m from the agent's centre to its surface
    assert loop.outsiders_seen == (OutsiderSeen(101, (8.0, 0.0, 10.0), 6.0),)
    status = build_status(loop, 1)
    assert status.outsiders == loop.outsiders_seen
    assert decode_status(encode_status(status)).outsiders == status.outsiders
    vehicle.s = VehicleSnapshot(position=HERE)  # gone from the table (stale)
    loop._fly(vehicle.s, now + 1 / 30)
    assert loop.outsiders_seen == () and build_status(loop, 1).outsiders == ()
    summary = run_summary(loop)
    loop.log_summary()
    log = events(tmp_path)
    drawn = [e for e in log if e["event"] == "outsider_drawn"]
    assert [(e["id"], e["distance"], e["age"]) for e in drawn] == [(101, 6.0, 0.5)]
    assert [e["id"] for e in log if e["event"] == "outsider_left"] == [101]
    assert summary["closest_outsider"] == 6.0
    # the box's nearest edge: 2 m west and 6 m north of here (the pole: sqrt(65) - 0.4 m)
    assert summary["closest_obstacle"] == pytest.approx(np.hypot(2.0, 6.0), abs=1e-4)
    (end,) = [e for e in log if e["event"] == "summary"]
    assert end["closest_outsider"] == 6.0 and end["closest_obstacle"] == summary["closest_obstacle"]


def test_an_outsider_comes_back_after_leaving_and_leaves_with_the_swarm(tmp_path: Path) -> None:
    loop, vehicle = swarming_loop(mission(), tmp_path)
    two = (outsider(30.0, 99.9), outsider(-5.0, 99.9, oid=0xABCDEF))
    for now, seen in ((100.0, two), (100.1, two[:1]), (100.2, two), (100.3, two)):
        vehicle.s = VehicleSnapshot(position=HERE, outsiders=seen)
        loop._fly(vehicle.s, now)
    assert [o.id for o in loop.outsiders_seen] == [0xABCDEF, 101]  # nearest first
    near, far = loop.outsiders_seen  # moved west 0.8 m (0.4 s at 2 m/s)
    assert far.distance == pytest.approx(30.0 - 0.8 - 2.0)  # 101: the mission's 2 m
    assert near.distance == pytest.approx(5.0 + 0.8 - 1.0)  # not in the mission: 1 m
    loop.life.state = State.HOLD  # out of the swarm: out of the picture
    loop._fly(vehicle.s, 100.4)
    assert loop.outsiders_seen == ()
    log = [(e["event"], e["id"]) for e in events(tmp_path) if e["event"].startswith("outsider_")]
    assert log == [("outsider_drawn", 0xABCDEF), ("outsider_drawn", 101),
                   ("outsider_left", 0xABCDEF), ("outsider_drawn", 0xABCDEF),
                   ("outsider_left", 101), ("outsider_left", 0xABCDEF)]


def test_no_outsider_class_draws_none_but_still_measures_obstacles(tmp_path: Path) -> None:
    m = mission(observation={"classes": {"outsider": None}})
    loop, vehicle = swarming_loop(m, tmp_path)
    vehicle.s = VehicleSnapshot(position=HERE, outsiders=(outsider(9.0, 99.9),))
    loop._fly(vehicle.s, 100.0)
    assert loop.outsiders_seen == () and build_status(loop, 1).outsiders == ()
    summary = run_summary(loop)
    assert summary["closest_outsider"] is None and summary["closest_obstacle"] > 0.0


def test_a_mission_without_a_world_changes_nothing(tmp_path: Path) -> None:
    loop, vehicle = swarming_loop(mission(world=None), tmp_path)
    assert loop.world_view is None and type(loop.runner.swarm.controller) is SwarmController
    vehicle.s = VehicleSnapshot(position=HERE, outsiders=(outsider(9.0, 99.9),))
    loop._fly(vehicle.s, 100.0)
    assert len(vehicle.accels) == 1 and loop.outsiders_seen == ()
    assert b"outsiders" not in encode_status(build_status(loop, 1))
    summary = run_summary(loop)
    assert "closest_outsider" not in summary and "closest_obstacle" not in summary
    loop.log_summary()
    assert not [e for e in events(tmp_path) if e["event"].startswith("outsider_")]


# ------------------------------------------------------------------ a rehearsal


@pytest.mark.timeout(300)
def test_a_rehearsed_swarm_passes_a_pole_in_its_way_without_contact(tmp_path: Path) -> None:
    """Three agents in a row (6 m apart, east) fly to a target 12 m north of the middle one;
    4 m north of it stands a pole 0.6 m beside its straight way (its sphere would touch
    it). The simulator flies this mission so too: the middle one goes round the pole."""
    from tests.rehearsal.flight import fault_mission
    from visswarm_fly.rehearsal.runner import Rehearsal

    data = fault_mission(3, "pole")
    data["world"] = {"obstacles": [{"cylinder": {"center": [6.6, 4.0], "radius": 0.3,
                                                 "top": 15.0}}]}
    out = tmp_path / "run"
    summary = Rehearsal(parse_mission(data, "pole.yaml"), yaml.safe_dump(data, sort_keys=False),
                        out).run()
    assert summary["outcome"] == "completed", summary["outcome"]
    closest = []
    for agent in (1, 2, 3):
        (path,) = (out / "agents").glob(f"agent-{agent}-*.jsonl")
        ends = [json.loads(x) for x in path.read_text().splitlines() if '"summary"' in x]
        closest.append(ends[-1]["closest_obstacle"])
    # every agent measured it; none came within its radius (0.5 m) of the pole's surface
    assert all(c is not None and c > 0.5 for c in closest), closest
    assert summary["contacts"] == 0
    track = [row.split(",") for row in (out / "trajectory.csv").read_text().splitlines()[1:]]
    north = max(float(r[3]) for r in track if r[1] == "2")
    assert north > 5.0, north  # the middle one went past the pole
