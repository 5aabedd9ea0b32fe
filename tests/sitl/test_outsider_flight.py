"""An outsider crossing a real flight: SITL stub, 3 onboard agents and the ground station
as real processes (real MAVSDK, real Zenoh on loopback, the shipped timeouts).

The stub reports the mission's scripted outsider (`world.traffic`) as ADSB_VEHICLE from
the mission's time 0 on (`launch.traffic_start`); it crosses the hovering swarm's place at
its altitude at 2 m/s. Every agent hears it through MAVSDK's transponder plugin and draws
it (its run log's `outsider_drawn`), the flight record gives its closest approach
(`summary.json` `closest_outsider`, `outsiders`), and the swarm keeps 2 m from its
surface, no contact, no pair below 3 m, everyone landed and disarmed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.parity.flights import with_stub_vehicle
from tests.ports import SITL
from visswarm_fly.launch.local_flight import FlightPlan, LocalFlight, warm_up

pytestmark = [pytest.mark.integration, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
OUTSIDER = 101
CLEARANCE = 2.0  # m, from an agent's centre to the outsider's surface (the crossing's bar)


def crossing_flight() -> dict[str, Any]:
    """3 agents over the fleet's homes hover about their centre for 55 s, then land; the
    outsider (radius 1 m) flies 90 m along y = 0 at 10 m, through their place at t = 28 s."""
    demo = yaml.safe_load((REPO / "mission" / "demo.yaml").read_text(encoding="utf-8"))
    return with_stub_vehicle({
        "name": "outsider-flight",
        "swarm": {"agents": 3, "radius": 0.5, "start": {
            "positions": [[0.0, 0.0, 10.0], [6.0, 0.0, 10.0], [12.0, 0.0, 10.0]], "jitter": 0.0}},
        "origin": demo["origin"],
        "observation": {**demo["observation"], "fadar": {"delay": 0.03, "jitter": 0.02}},
        "controller": demo["controller"],
        "world": {"traffic": [{"id": OUTSIDER, "radius": 1.0,
                               "path": [[5.0, -40.0, 0.0, 10.0], [50.0, 50.0, 0.0, 10.0]]}]},
        "sim": {"duration": 62.0, "max_speed": 3.0, "max_accel": 3.0, "seed": 0},
        "flight": {"takeoff_altitude": 10.0, "max_speed": 3.0, "max_accel": 3.0,
                   "geofence": {"min": [-60.0, -40.0, -1.0], "max": [70.0, 40.0, 25.0]}},
        "steps": [
            {"at": 0.0, "name": "hover", "target": {"agents": "all", "position": [6.0, 0.0, 10.0]}},
            {"at": 55.0, "name": "land", "land": {"agents": "all"}},
        ],
    })


def _events(log_dir: Path, name: str) -> list[dict[str, Any]]:
    lines = [json.loads(line) for p in sorted(log_dir.glob("*.jsonl"))
             for line in p.read_text().splitlines() if line.strip()]
    return [e for e in lines if e.get("event") == name]


@pytest.mark.timeout(400)
def test_an_outsider_crossing_the_swarm_is_drawn_recorded_and_kept_clear(tmp_path: Path) -> None:
    mission = crossing_flight()
    warm_up(tmp_path / "warm-up", mission)  # the world's kernels compiled before any agent
    flight = LocalFlight(tmp_path / "flight", FlightPlan("outsider", mission, ports=SITL))
    try:
        flight.start()
        flight.wait_swarming()
        report = flight.finish(timeout=200.0)
    finally:
        flight.close()
    report.assert_safe()
    summary = report.summary
    assert summary is not None and summary["outcome"] == "completed", summary
    # Every agent heard the outsider and drew it.
    for k in (1, 2, 3):
        drawn = _events(report.logs / f"agent-{k}", "outsider_drawn")
        assert [e["id"] for e in drawn][:1] == [OUTSIDER], f"agent {k}: {drawn}"
    # The flight record: its closest approach, kept clear; no contact.
    assert summary["closest_outsider"] is not None, summary
    assert summary["closest_outsider"] >= CLEARANCE, summary["closest_outsider"]
    assert summary["contacts"] == 0
    seen = summary["outsiders"][str(OUTSIDER)]
    assert seen["closest"] == summary["closest_outsider"] and seen["seen_by"] == [1, 2, 3], seen
