"""The demo mission for N agents: `mission/demo.yaml` with its swarm cut or grown to N.

Start positions keep the file's row (6 m apart along x, like the SITL fleet's homes) and
grow along it; step agent lists keep only ids <= N, and a step left with no agent is
dropped (its trigger goes with it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from visswarm_fly.errors import InputError
from visswarm_fly.mission.bundled import bundled_mission

SPACING = 6.0  # m, the SITL fleet's default spacing of homes along x


def default_demo_mission() -> Path:
    """`mission/demo.yaml` as shipped (the checkout's, or the installed package data)."""
    return bundled_mission("demo")


def scaled_mission_text(path: Path, agents: int) -> str:
    """The YAML text of the mission at `path` for `agents` agents (unchanged if it has them)."""
    try:
        data: dict[str, Any] = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as error:
        raise InputError(f"{path}: cannot read the demo mission: {error}") from error
    swarm = data["swarm"]
    if swarm.get("agents") == agents:
        return path.read_text(encoding="utf-8")
    if "positions" not in swarm.get("start", {}):
        raise InputError(f"{path}: swarm.start: --agents needs a `positions` start to cut or grow")
    positions = [list(p) for p in swarm["start"]["positions"]]
    while len(positions) < agents:
        last = positions[-1]
        positions.append([last[0] + SPACING, last[1], last[2]])
    swarm["agents"] = agents
    swarm["start"]["positions"] = positions[:agents]
    steps = []
    for step in data.get("steps", []):
        kept = dict(step)
        for key, action in step.items():
            if isinstance(action, dict) and isinstance(action.get("agents"), list):
                ids = [i for i in action["agents"] if i <= agents]
                if not ids:
                    kept = {}
                    break
                kept[key] = {**action, "agents": ids}
        if kept:
            steps.append(kept)
    data["steps"] = steps
    header = f"# {path.name} scaled to {agents} agents by visswarm-fly demo\n"
    return header + yaml.safe_dump(data, sort_keys=False)
