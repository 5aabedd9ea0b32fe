"""A sweep's runs: the grid of its varied settings × its seeds, each a mission (pure).

A run's mission is the base mission file's YAML mapping with the `set` and then the run's
`vary` values written in at their dotted keys and `sim.seed` set to the run's seed, then
validated by the one mission loader (`parse_mission`). `swarm.agents` is the exception: it
is applied the way `visswarm-fly sim --agents` does (a grid start re-gridded around the same
centre), because the start grid must match the count.

A run's directory is `run-<hash>`, the hash of everything the run's mission is made of (the
base mapping with its overrides, and the agent count): a changed base mission, `set` or
seed list gives new directories, and the same settings always the same one (resume).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.mission.fields import MAX_AGENTS
from visswarm_fly.mission.schema import Mission
from visswarm_fly.sweep.spec import SweepSpec
from visswarm_fly.yaml_file import load_yaml

AGENTS_KEY = "swarm.agents"
SEED_KEY = "sim.seed"


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its varied settings, its seed and the mission data it flies."""

    index: int  # position in the plan (settings-major, seeds-minor)
    settings: tuple[tuple[str, JsonValue], ...]  # (dotted key, value) of the varied keys
    seed_index: int
    seed: int
    data: JsonObject  # the mission mapping, overrides applied (not swarm.agents)
    agents: int | None  # swarm.agents, when set or varied
    run_id: str  # "run-<12 hex>"

    @property
    def label(self) -> str:
        shown = " ".join(f"{key.split('.')[-1]}={shown_value(v)}" for key, v in self.settings)
        return f"{shown} seed#{self.seed_index}"


def shown_value(value: object) -> str:
    """A setting's value as sweep.csv and the pictures show it (null as `null`)."""
    return (
        json.dumps(value) if value is None or isinstance(value, list | dict | bool) else str(value)
    )


class OverrideError(ValueError):
    """A dotted key that cannot be written into the mapping (the problem, no file)."""


def set_dotted(data: JsonObject, key: str, value: JsonValue) -> None:
    """Write `value` at `key` ("a.b.c"; a whole number indexes a list) into `data`,
    making missing mappings on the way."""
    parts = key.split(".")
    here: JsonValue = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(here, list):
            if not part.isdigit() or int(part) >= len(here):
                raise OverrideError(
                    f"{'.'.join(parts[:depth])} is a list of {len(here)}: "
                    f"{quoted(part)} is not an index of it"
                )
            index = int(part)
            if last:
                here[index] = value
            else:
                here = here[index]
            continue
        if not isinstance(here, dict):
            raise OverrideError(f"{'.'.join(parts[:depth])} is {quoted(here)}, not a mapping")
        if last:
            here[part] = value
        else:
            if here.get(part) is None:
                here[part] = {}
            here = here[part]


def _run_id(data: JsonObject, agents: int | None) -> str:
    blob = json.dumps({"mission": data, "agents": agents}, sort_keys=True, default=repr)
    return "run-" + hashlib.sha256(blob.encode()).hexdigest()[:12]


def _mission_data(
    base: JsonObject, overrides: list[tuple[str, str, JsonValue]], source: str
) -> tuple[JsonObject, int | None]:
    """`base` with (section, key, value) overrides written in, and the agent count."""
    data = copy.deepcopy(base)
    agents: int | None = None
    for section, key, value in overrides:
        if key == AGENTS_KEY:
            if (
                isinstance(value, bool)
                or not isinstance(value, int)
                or not 1 <= value <= MAX_AGENTS
            ):
                raise InputError(
                    f"{source}: {section}.{key}: must be a whole number in [1, {MAX_AGENTS}], "
                    f"got {quoted(value)}"
                )
            agents = value
            continue
        try:
            set_dotted(data, key, copy.deepcopy(value))
        except OverrideError as error:
            raise InputError(f"{source}: {section}.{key}: {error}") from None
    return data, agents


def plan_runs(spec: SweepSpec, base: JsonObject) -> list[Run]:
    """Every run: the settings grid (first key slowest) × the seeds."""
    runs: list[Run] = []
    fixed = [("set", key, value) for key, value in spec.fixed]
    for values in itertools.product(*(v for _, v in spec.vary)):
        settings = tuple(zip(spec.keys, values, strict=True))
        for seed_index, seed in enumerate(spec.seeds):
            data, agents = _mission_data(
                base,
                [*fixed, *(("vary", k, v) for k, v in settings), ("seeds", SEED_KEY, seed)],
                spec.source,
            )
            runs.append(Run(
                index=len(runs), settings=settings, seed_index=seed_index, seed=seed,
                data=data, agents=agents, run_id=_run_id(data, agents),
            ))
    return runs


def build_mission(data: JsonObject, agents: int | None, source: str) -> Mission:
    """The validated mission of a run (`source`: the base mission file, for messages)."""
    from visswarm_fly.mission.loader import parse_mission
    from visswarm_fly.sim.agent_count import with_agent_count

    mission = parse_mission(copy.deepcopy(data), source)
    if agents is not None:
        swarm = data["swarm"]  # the loader checked it: a mapping with a `start`
        start = swarm["start"] if isinstance(swarm, dict) else None
        mission = with_agent_count(mission, agents, start)
    return mission


def _problem(message: str, source: str, key: str) -> str:
    """The loader's `SOURCE: FIELD: PROBLEM` without the source (and the field, when it is
    the key itself)."""
    rest = message.removeprefix(f"{source}: ")
    return rest.removeprefix(f"{key}: ")


def read_base(spec: SweepSpec) -> JsonObject:
    """The base mission's YAML mapping, checked to be one (the loader checks the rest)."""
    data: JsonValue = load_yaml(spec.mission)
    if not isinstance(data, dict):
        raise InputError(f"{spec.mission}: (top level): must be a mapping, got {quoted(data)}")
    return data


def check_plan(spec: SweepSpec, base: JsonObject, runs: list[Run]) -> None:
    """Every key alone, then every setting of the grid, through the mission loader and the
    simulator's cost check: one line `SWEEP: vary.KEY: PROBLEM` (or `set.KEY`) when bad."""
    from visswarm_fly.mission.cost import check_cost

    mission_source = str(spec.mission)
    fixed = [("set", key, value) for key, value in spec.fixed]
    alone = [*fixed, *(("vary", key, value) for key, values in spec.vary for value in values)]
    for section, key, value in alone:
        overrides = [*(fixed if section == "vary" else []), (section, key, value)]
        try:
            data, agents = _mission_data(base, overrides, spec.source)
            build_mission(data, agents, mission_source)
        except InputError as error:
            if str(error).startswith(f"{spec.source}: "):
                raise
            problem = _problem(str(error), mission_source, key)
            raise InputError(f"{spec.source}: {section}.{key}: {problem}") from None
    for run in runs:
        if run.seed_index != 0:
            continue
        try:
            check_cost(build_mission(run.data, run.agents, mission_source))
        except InputError as error:
            shown = ", ".join(f"{k}={shown_value(v)}" for k, v in run.settings)
            problem = str(error).removeprefix(f"{mission_source}: ")
            raise InputError(f"{spec.source}: vary: the setting {shown}: {problem}") from None


__all__ = [
    "Run", "build_mission", "check_plan", "plan_runs", "read_base", "set_dotted", "shown_value",
]
