"""A rehearsed crossing: the mission's outsider reaches every vehicle as the SITL stub reports it.

Four agents hover 15 m up while an outsider of radius 1 m crosses their place at 2 m/s
(`world.traffic`, mission times 5 to 35 s). Each rehearsed vehicle hears it as ADSB_VEHICLE
at the stub's 2 Hz through the agent's own `OutsiderTable` (recorded from the snapshots the
agent itself takes, so the recording changes nothing): where the path has it at the report's
mission time (mission time 0 = swarm on), gone once stale after the path ends. Every
agent's log shows it drawn, the swarm keeps 2 m from its surface (measured from
trajectory.csv against the path), and a second rehearsal gives the same run directory.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.agent.harness import log_events
from visswarm_fly.agent.outsiders import STALE_AFTER
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.core.obstacles import traffic_at
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.rehearsal import model_vehicle
from visswarm_fly.rehearsal.runner import Rehearsal
from visswarm_fly.rundir.layout import TRAJECTORY_COLUMNS
from visswarm_fly.rundir.reading import read_table
from visswarm_fly.sitl.traffic import ADSB_RATE_HZ

pytestmark = pytest.mark.timeout(900)  # wall s: a low-priority run beside busy ones is slow

AGENTS = 4
OUTSIDER = 101
FIRST, LAST = 5.0, 35.0  # s of mission time: the outsider's path
KEEP = 2.0  # m from the outsider's surface to every agent's centre
MISSION = f"""\
name: crossing-small
swarm:
  agents: {AGENTS}
  radius: 0.5
  start:
    grid: {{shape: [2, 2, 1], spacing: 6.0, center: [0.0, 0.0, 15.0]}}
    jitter: 0.2
observation:
  noise_std: 0.05
controller:
  response: planar
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
  target: {{kp: 0.2, ki: 0.0, kd: 0.9, max: 0.5}}
world:
  traffic:
    - id: {OUTSIDER}
      radius: 1.0
      path: [[{FIRST}, -30.0, 0.0, 15.0], [{LAST}, 30.0, 0.0, 15.0]]
sim:
  duration: 45.0
  seed: 12
flight:
  geofence: {{min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}}
steps:
  - at: 0.0
    name: hover
    target: {{agents: all, position: [0.0, 0.0, 15.0]}}
"""
SAME = ("trajectory.csv", "metrics.csv", "summary.json", "ground.log")


def _rehearse(base: Path, name: str) -> Rehearsal:
    path = base / "crossing-small.yaml"
    path.write_text(MISSION)
    mission = load_mission(path)
    rehearsal = Rehearsal(mission, MISSION, base / name, seed=mission.sim.seed)
    rehearsal.run()
    return rehearsal


@pytest.fixture(scope="module")
def crossing(tmp_path_factory: pytest.TempPathFactory) -> tuple[Rehearsal, dict[int, list[Any]]]:
    """The rehearsal, and each agent's (monotonic s, outsiders) of every snapshot it took."""
    seen: dict[int, list[Any]] = {}
    original = model_vehicle.ModelVehicle.snapshot

    def recording(self: model_vehicle.ModelVehicle) -> VehicleSnapshot:
        snapshot = original(self)
        seen.setdefault(self.system_id, []).append((self.clock.monotonic(), snapshot.outsiders))
        return snapshot

    patch = pytest.MonkeyPatch()
    patch.setattr(model_vehicle.ModelVehicle, "snapshot", recording)
    try:
        rehearsal = _rehearse(tmp_path_factory.mktemp("crossing"), "a")
    finally:
        patch.undo()
    return rehearsal, seen


def test_every_vehicle_hears_the_outsider_where_its_path_has_it(
    crossing: tuple[Rehearsal, dict[int, list[Any]]],
) -> None:
    rehearsal, seen = crossing
    station = rehearsal.station
    assert station is not None and station.t0 is not None
    t0 = station.t0
    (outsider,) = rehearsal.mission.world.traffic  # type: ignore[union-attr]
    assert sorted(seen) == list(range(1, AGENTS + 1))
    for agent, snapshots in seen.items():
        heard = [(now, o) for now, outsiders in snapshots for o in outsiders]
        assert heard, f"agent {agent} never heard the outsider"
        assert {o.id for _, o in heard} == {OUTSIDER}
        for now, o in heard:
            t = o.received - t0  # the report's mission time
            assert FIRST - 1e-6 <= t <= LAST + 1e-6, (agent, t)
            expected = outsider.position(t)
            assert expected is not None
            # the stub's spherical geodesy against the agent's WGS-84: 0.3 % east at 50 deg N
            tolerance = 0.05 + 0.005 * max(abs(c) for c in expected)
            assert o.position == pytest.approx(expected, abs=tolerance), (agent, t)
            assert o.velocity == pytest.approx((2.0, 0.0, 0.0), abs=0.02)
            assert now - o.stamp <= STALE_AFTER  # stale ones are dropped
        received = sorted({o.received for _, o in heard})
        assert received[0] - t0 < FIRST + 1.0 / ADSB_RATE_HZ + 1e-6  # from its first time on
        gaps = np.diff(received)
        assert gaps == pytest.approx(1.0 / ADSB_RATE_HZ, abs=1e-6)  # the stub's 2 Hz
        last_heard = max(now for now, _ in heard) - t0
        assert LAST < last_heard <= LAST + 1.0 / ADSB_RATE_HZ + STALE_AFTER + 0.1
        assert snapshots[-1][1] == ()  # gone at the end


def test_every_agent_draws_it_and_the_swarm_keeps_clear(
    crossing: tuple[Rehearsal, dict[int, list[Any]]],
) -> None:
    rehearsal, _ = crossing
    out = rehearsal.out_dir
    for agent in range(1, AGENTS + 1):
        heard = log_events(out / "agents", agent, "outsider")
        assert [e["what"] for e in heard] == ["heard", "gone"], agent
        drawn = log_events(out / "agents", agent, "outsider_drawn")
        assert drawn and drawn[0]["id"] == OUTSIDER, agent
    rows = read_table(out / "trajectory.csv", TRAJECTORY_COLUMNS)
    world = rehearsal.mission.world
    assert world is not None
    closest = np.inf
    for t, _, x, y, z in rows[:, :5]:
        state = traffic_at(world.traffic, float(t))
        if len(state.ids):
            d = np.linalg.norm(state.centres[0] - (x, y, z)) - state.radii[0]
            closest = min(closest, float(d))
    assert KEEP <= closest < 20.0  # the outsider passed near, and no agent within 2 m of it
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "completed" and summary["contacts"] == 0
    if summary.get("closest_outsider") is not None:  # the agents' statuses carry what they draw
        assert summary["closest_outsider"] >= KEEP


def test_a_second_rehearsal_is_the_same_byte_for_byte(
    crossing: tuple[Rehearsal, dict[int, list[Any]]], tmp_path: Path
) -> None:
    first = crossing[0].out_dir
    second = _rehearse(tmp_path, "b").out_dir
    for name in SAME:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    logs = sorted(p.name for p in (first / "agents").glob("*.jsonl"))
    assert len(logs) == AGENTS
    for name in logs:
        assert (first / "agents" / name).read_bytes() == (second / "agents" / name).read_bytes()
