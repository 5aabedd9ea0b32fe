"""A real `mission run` never sends a step's target below the ground or outside the
mission's geofence: it refuses it itself, says so, and lists it in summary.json `refused`
with the words the agents (and the simulator's agents) use; the rest of the mission flies."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.ground.flight_logs import assert_no_traceback
from tests.ground.standin import StandIn, run_standins
from tests.ports import free_port_block
from visswarm_fly.fadar.session import loopback_settings, open_session
from visswarm_fly.launch.ports import zenoh_args
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.orders import Target

pytestmark = [pytest.mark.integration, pytest.mark.timeout(150)]
SWARM = "refp"
MISSION = {
    "name": "refp",
    "swarm": {"agents": 2, "radius": 0.5,
              "start": {"positions": [[0.0, 0.0, 5.0], [6.0, 0.0, 5.0]]}},
    "flight": {"takeoff_altitude": 5.0,
               "geofence": {"min": [-20.0, -20.0, -1.0], "max": [30.0, 20.0, 20.0]}},
    "sim": {"duration": 6.0},
    "steps": [
        {"at": 1.0, "name": "dig", "target": {"agents": "all", "position": [0.0, 0.0, -50.0]}},
        {"at": 2.0, "name": "away", "target": {"agents": [2], "position": [0.0, 90.0, 5.0]}},
        {"at": 3.0, "name": "fine", "target": {"agents": "all", "position": [3.0, 3.0, 5.0]}},
        {"at": 5.0, "land": {"agents": "all"}},
    ],
}


@pytest.mark.asyncio
async def test_the_station_refuses_a_step_s_point_the_agents_must_not_fly_to(
    tmp_path: Path,
) -> None:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION))
    mission = load_mission(path)
    base = free_port_block(3)
    out = tmp_path / "run"
    session = await asyncio.to_thread(open_session, loopback_settings(base, 1, 2))
    standins = [StandIn(k, mission, SWARM, after_takeoff="hold", flies=True) for k in (1, 2)]
    stop = asyncio.Event()
    serving = asyncio.create_task(run_standins(session, standins, stop))
    try:
        ground = await asyncio.to_thread(
            subprocess.run,
            [sys.executable, "-m", "visswarm_fly.cli", "mission", "run", str(path), "--out",
             str(out), "--swarm", SWARM, *zenoh_args(base, 0, 2)],
            capture_output=True, text=True, timeout=120,
        )
    finally:
        stop.set()
        await serving
        await asyncio.to_thread(session.close)
    assert ground.returncode == 0, ground.stdout + ground.stderr
    # `check`'s warnings first, then the station's own refusal
    assert "warning: step 0 (dig): target [0, 0, -50] is below the ground" in ground.stderr
    summary = json.loads((out / "summary.json").read_text())
    refused = [(r["step"], r["agent"], r["kind"], r["reason"]) for r in summary["refused"]]
    assert refused == [
        (0, 1, "target", "target refused: [0, 0, -50] is below the ground (z < 0)"),
        (0, 2, "target", "target refused: [0, 0, -50] is below the ground (z < 0)"),
        (1, 2, "target", "target refused: [0, 90, 5] is outside the geofence (flight.geofence)"),
    ], refused
    for s in standins:  # no refused point was sent; the fine one was
        sent = [c.order.position for c in s.commands if isinstance(c.order, Target)]
        assert sent == [(3.0, 3.0, 5.0)], (s.agent_id, sent)
    assert "agent 1: target refused: [0, 0, -50] is below the ground (z < 0) (not sent)" in (
        out / "ground.log").read_text()
    assert_no_traceback(out)
