"""Small missions for the simulator tests, built from YAML-like dicts through the real loader."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.mission.schema import Mission
from visswarm_fly.sim.runner import SimOutcome, Simulation

BASE: dict[str, Any] = {
    "name": "test",
    "swarm": {
        "agents": 4,
        "radius": 0.5,
        "start": {"grid": {"shape": [2, 2, 1], "spacing": 6.0, "center": [0.0, 0.0, 10.0]}},
    },
    "controller": {"response": "spherical"},
    "sim": {"duration": 5.0, "seed": 0},
}


def mission_data(**sections: Any) -> dict[str, Any]:
    """BASE with top-level sections replaced (`swarm`, `controller`, ...) or merged (`sim`)."""
    data = copy.deepcopy(BASE)
    for key, value in sections.items():
        if key in ("sim", "observation") and isinstance(value, dict):
            data.setdefault(key, {}).update(value)
        else:
            data[key] = value
    return data


def make_mission(**sections: Any) -> Mission:
    return parse_mission(mission_data(**sections), "test.yaml")


def write_mission(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def simulate(
    tmp_path: Path, mission: Mission, name: str = "run", plots: bool = False
) -> SimOutcome:
    """Run `mission` into tmp_path/name (plots off unless asked: they cost ~1 s)."""
    return Simulation(mission, tmp_path / name, plots=plots).run()
