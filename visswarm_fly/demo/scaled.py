"""The demo mission for N agents: `mission/demo.yaml` with its swarm cut or grown to N.

Start positions keep the file's row (6 m apart along x, like the SITL fleet's homes) and
grow along it; step agent lists keep only ids <= N, and a step left with no agent is
dropped (its trigger goes with it).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.mission.bundled import bundled_mission

SPACING = 6.0  # m, the SITL fleet's default spacing of homes along x


def default_demo_mission() -> Path:
    """`mission/demo.yaml` as shipped (the checkout's, or the installed package data)."""
    return bundled_mission("demo")


def _mapping(value: JsonValue, path: Path, where: str) -> JsonObject:
    if not isinstance(value, dict):
        raise InputError(f"{path}: {where}: must be a mapping, got {quoted(value)}")
    return value


def _sequence(value: JsonValue, path: Path, where: str) -> list[JsonValue]:
    if not isinstance(value, list):
        raise InputError(f"{path}: {where}: must be a list, got {quoted(value)}")
    return value


def _grown(positions: list[list[JsonValue]], agents: int, path: Path) -> list[JsonValue]:
    """`positions` ([x, y, z] m rows) continued along x, SPACING apart, to `agents` rows."""
    while len(positions) < agents:
        last = positions[-1]
        x = last[0]
        if not isinstance(x, int | float):
            raise InputError(f"{path}: swarm.start.positions: x must be a number, got {quoted(x)}")
        positions.append([x + SPACING, last[1], last[2]])
    return list(positions[:agents])


def _kept_agents(agents_of_step: list[JsonValue], agents: int) -> list[JsonValue]:
    """The ids of a step's agent list that remain in a swarm of `agents`."""
    return [i for i in agents_of_step if isinstance(i, int | float) and i <= agents]


def scaled_mission_text(path: Path, agents: int) -> str:
    """The YAML text of the mission at `path` for `agents` agents (unchanged if it has them).

    `path` is a mission file the loader accepts (the demo checks it first): a shape other
    than a mission's is an InputError naming the field."""
    try:
        raw: JsonValue = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as error:
        raise InputError(f"{path}: cannot read the demo mission: {error}") from error
    data = _mapping(raw, path, "(top level)")
    swarm = _mapping(data["swarm"], path, "swarm")
    if swarm.get("agents") == agents:
        return path.read_text(encoding="utf-8")
    start = swarm.get("start", {})
    if not isinstance(start, dict) or "positions" not in start:
        raise InputError(f"{path}: swarm.start: --agents needs a `positions` start to cut or grow")
    rows = _sequence(start["positions"], path, "swarm.start.positions")
    positions = [list(_sequence(p, path, "swarm.start.positions")) for p in rows]
    swarm["agents"] = agents
    start["positions"] = _grown(positions, agents, path)
    steps: list[JsonValue] = []
    for entry in _sequence(data.get("steps", []), path, "steps"):
        step = _mapping(entry, path, "steps")
        kept = dict(step)
        for key, action in step.items():
            if isinstance(action, dict) and isinstance(action.get("agents"), list):
                ids = _kept_agents(_sequence(action["agents"], path, f"steps.{key}"), agents)
                if not ids:
                    kept = {}
                    break
                kept[key] = {**action, "agents": ids}
        if kept:
            steps.append(kept)
    data["steps"] = steps
    header = f"# {path.name} scaled to {agents} agents by visswarm-fly demo\n"
    return header + yaml.safe_dump(data, sort_keys=False)
