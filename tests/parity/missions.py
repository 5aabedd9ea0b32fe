"""The parity missions (YAML-like dicts): the demo flown for real (tests/parity), every one
rehearsed and simulated (tests/rehearsal/test_parity.py).

Every one has the stub's vehicle settings in `sim:` (flights.STUB_VEHICLE) and flies with the
shipped flight timeouts.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from tests.parity.flights import with_stub_vehicle

REPO = Path(__file__).resolve().parents[2]
ROW = [[6.0 * i, 0.0, 10.0] for i in range(5)]  # over the SITL fleet's homes, 10 m up


def _flight(data: dict[str, Any]) -> dict[str, Any]:
    data = copy.deepcopy(data)
    # What a flight's agents see of each other: poses at observation.fadar's 10 Hz, a few
    # hundredths of a second on their way over loopback (the autopilot's telemetry, Zenoh),
    # drawn compensated (the flight's defaults). The simulator models the same; the flight
    # ignores delay/jitter (simulator-only keys, not in the settings hash).
    observation = data.setdefault("observation", {})
    observation["fadar"] = {**observation.get("fadar", {}), "delay": 0.03, "jitter": 0.02}
    return with_stub_vehicle(data)


def demo() -> dict[str, Any]:
    """mission/demo.yaml as shipped (5 agents: hold the row, shared goal, leaders back, land)."""
    data = yaml.safe_load((REPO / "mission" / "demo.yaml").read_text(encoding="utf-8"))
    return _flight(data)


def _base(name: str, positions: list[list[float]], steps: list[dict[str, Any]]) -> dict[str, Any]:
    demo_data = yaml.safe_load((REPO / "mission" / "demo.yaml").read_text(encoding="utf-8"))
    data = {
        "name": name,
        "swarm": {"agents": len(positions), "radius": 0.5,
                  "start": {"positions": positions, "jitter": 0.0}},
        "origin": demo_data["origin"],
        "observation": demo_data["observation"],
        "controller": demo_data["controller"],  # the demo's gains
        "sim": {"duration": 100.0, "max_speed": 3.0, "max_accel": 3.0, "seed": 0},
        "flight": {"takeoff_altitude": 10.0, "max_speed": 3.0, "max_accel": 3.0,
                   "geofence": {"min": [-30.0, -30.0, -1.0], "max": [60.0, 60.0, 25.0]}},
        "steps": steps,
    }
    return _flight(data)


def no_goal() -> dict[str, Any]:
    """4 agents after take-off: swarm on holding their places for 40 s, land."""
    square = [[0.0, 0.0, 10.0], [7.0, 0.0, 10.0], [0.0, 7.0, 10.0], [7.0, 7.0, 10.0]]
    return _base("parity-no-goal", square, [
        {"at": 0.0, "name": "hold", "target": {"agents": "all", "position": "here"}},
        {"at": 40.0, "name": "land", "land": {"agents": "all"}},
    ])


def leaders_followers() -> dict[str, Any]:
    """5 agents in a row: all followers, the middle three lead them 20 m north, 3 is
    released and 2 and 4 lead back, then everyone home and land (both `until` steps on
    their condition: the land step only once the whole swarm has settled on its target,
    so that where it lands is the mission's, not a moment of a swarm still turning)."""
    return _base("parity-leaders-followers", ROW, [
        {"at": 0.0, "name": "leaders go",
         "target": {"agents": [2, 3, 4], "position": [12.0, 20.0, 10.0]}},
        {"until": {"com_within": 3.0, "speed_below": 0.3, "timeout": 45.0},
         "name": "release 3", "release": {"agents": [3]}},
        {"after": 0.0, "name": "2 and 4 lead back",
         "target": {"agents": [2, 4], "position": [12.0, 5.0, 10.0]}},
        {"after": 15.0, "name": "all home",
         "target": {"agents": "all", "position": [12.0, 5.0, 10.0]}},
        {"until": {"com_within": 1.0, "speed_below": 0.3, "timeout": 40.0},
         "name": "land", "land": {"agents": "all"}},
    ])


def refusal() -> dict[str, Any]:
    """2 agents: swarm off, a target while holding (refused), swarm on, land."""
    return _base("parity-refusal", ROW[:2], [
        {"at": 0.0, "name": "hold", "target": {"agents": "all", "position": "here"}},
        {"at": 2.0, "name": "swarm off", "swarm": {"agents": "all", "state": "off"}},
        {"at": 4.0, "name": "too early",
         "target": {"agents": "all", "position": [3.0, 10.0, 10.0]}},
        {"at": 6.0, "name": "swarm on", "swarm": {"agents": "all", "state": "on"}},
        {"at": 10.0, "name": "land", "land": {"agents": "all"}},
    ])
