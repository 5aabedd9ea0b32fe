"""The sweep file: YAML -> a validated, frozen `SweepSpec` (one-line errors, exit 2).

```yaml
mission: limited-range               # base mission: a path relative to this file, or a bundled name
vary:                                # dotted mission keys -> values; the runs are their grid
  controller.s_att: [2.7, 3.0, 3.3]                   # a list
  observation.range: {from: 10.0, to: 20.0, steps: 3}  # evenly spaced, both ends included
  controller.drag: {uniform: [0.02, 0.1], count: 4, seed: 1}  # random draws (numpy, seeded)
seeds: {count: 10, root: 0}          # sim.seed of each run: SeedSequence(root).spawn(count)
set: {sim.duration: 60.0}            # fixed overrides, dotted keys too
collect: [torn_apart, min_dmin]      # the figures in sweep.csv / sweep.png (default: all)
```

`{from, to, steps}` with two whole numbers gives whole numbers (e.g. `swarm.agents`);
`null` in a list is a YAML null (e.g. `observation.range: [null, 15.0]`: unlimited and 15 m).
Whether a key exists and its values are valid is the mission loader's call (`plan`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TypeGuard

import numpy as np

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.yaml_file import load_yaml

MAX_VALUES = 1_000  # values of one varied key
MAX_RUNS = 100_000  # settings × seeds of one sweep
MAX_SEEDS = 10_000
TOP_KEYS = ("mission", "vary", "seeds", "set", "collect")


@dataclass(frozen=True)
class SweepSpec:
    """A sweep file, read: the base mission, the varied keys and their values, the seeds."""

    source: str  # the sweep file (for messages)
    name: str  # the sweep file's stem
    mission: Path  # the base mission file
    vary: tuple[tuple[str, tuple[JsonValue, ...]], ...]  # (dotted key, values), in file order
    seeds: tuple[int, ...]  # sim.seed of run 0, 1, ... of every setting
    seed_root: int
    fixed: tuple[tuple[str, JsonValue], ...]  # `set`: (dotted key, value)
    collect: tuple[str, ...] | None  # None: every figure

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.vary)


def derive_seeds(root: int, count: int) -> tuple[int, ...]:
    """`count` independent 32-bit seeds from `root` (numpy SeedSequence(root).spawn(count))."""
    children = np.random.SeedSequence(root).spawn(count)
    return tuple(int(child.generate_state(1, dtype=np.uint32)[0]) for child in children)


def _fail(source: str, where: str, problem: str) -> InputError:
    return InputError(f"{source}: {where}: {problem}")


def _is_number(value: object) -> TypeGuard[int | float]:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _whole(source: str, where: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise _fail(source, where, f"must be a whole number in [{lo}, {hi}], got {quoted(value)}")
    return int(value)


def _check_key(source: str, section: str, key: object) -> str:
    parts = key.split(".") if isinstance(key, str) else []
    if not parts or not all(parts):
        raise _fail(source, section, f"{quoted(key)} is not a dotted mission key (a.b.c)")
    return str(key)


def _range_values(
    source: str, where: str, spec: JsonObject
) -> tuple[int, ...] | tuple[float, ...]:
    unknown = set(spec) - {"from", "to", "steps"}
    if unknown:
        raise _fail(source, where, f"unknown key {quoted(sorted(unknown)[0])} of a range")
    lo, hi = spec.get("from"), spec.get("to")
    if not isinstance(lo, int | float) or not isinstance(hi, int | float):
        raise _fail(source, where, "a range needs numbers `from` and `to`")
    if not _is_number(lo) or not _is_number(hi):
        raise _fail(source, where, "a range needs finite numbers `from` and `to`")
    steps = _whole(source, f"{where}.steps", spec.get("steps"), 1, MAX_VALUES)
    values = np.linspace(float(lo), float(hi), steps) if steps > 1 else np.array([float(lo)])
    if isinstance(lo, int) and isinstance(hi, int):
        whole = tuple(round(float(v)) for v in values)
        if len(set(whole)) != len(whole):
            raise _fail(source, where, f"{steps} whole numbers from {lo} to {hi} repeat")
        return whole
    return tuple(float(v) for v in values)


def _uniform_values(source: str, where: str, spec: JsonObject) -> tuple[float, ...]:
    unknown = set(spec) - {"uniform", "count", "seed"}
    if unknown:
        raise _fail(source, where, f"unknown key {quoted(sorted(unknown)[0])} of random draws")
    bounds = spec["uniform"]
    numbers = [b for b in bounds if _is_number(b)] if isinstance(bounds, list) else []
    if (
        not isinstance(bounds, list)
        or len(bounds) != 2
        or len(numbers) != 2
        or not numbers[0] < numbers[1]
    ):
        raise _fail(
            source, f"{where}.uniform", f"must be [low, high], low < high, got {quoted(bounds)}"
        )
    count = _whole(source, f"{where}.count", spec.get("count"), 1, MAX_VALUES)
    seed = _whole(source, f"{where}.seed", spec.get("seed", 0), 0, 2**32 - 1)
    draws = np.random.default_rng(seed).uniform(float(numbers[0]), float(numbers[1]), count)
    return tuple(float(v) for v in draws)


def _values(source: str, key: str, raw: JsonValue) -> tuple[JsonValue, ...]:
    where = f"vary.{key}"
    values: tuple[JsonValue, ...]
    if isinstance(raw, list):
        values = tuple(raw)
    elif isinstance(raw, dict) and "uniform" in raw:
        values = _uniform_values(source, where, raw)
    elif isinstance(raw, dict):
        values = _range_values(source, where, raw)
    else:
        raise _fail(
            source, where,
            f"must be a list, {{from, to, steps}} or {{uniform: [a, b], count}}, got {quoted(raw)}",
        )
    if not values:
        raise _fail(source, where, "no values (an empty list)")
    if len(values) > MAX_VALUES:
        raise _fail(source, where, f"more than {MAX_VALUES} values")
    if any(isinstance(v, dict) for v in values):
        raise _fail(source, where, "a value must be a number, text, null or a list")
    if len({repr(v) for v in values}) != len(values):
        raise _fail(source, where, "a value is listed twice")
    return values


def _seeds(source: str, raw: JsonValue) -> tuple[int, tuple[int, ...]]:
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise _fail(source, "seeds", f"must be a mapping {{count, root}}, got {quoted(raw)}")
    unknown = set(raw) - {"count", "root"}
    if unknown:
        raise _fail(source, f"seeds.{sorted(unknown)[0]}", "unknown key (count, root)")
    count = _whole(source, "seeds.count", raw.get("count", 1), 1, MAX_SEEDS)
    root = _whole(source, "seeds.root", raw.get("root", 0), 0, 2**63 - 1)
    return root, derive_seeds(root, count)


def resolve_base(source: Path, name: object) -> Path:
    """The base mission: a file relative to the sweep file, else a bundled mission's name."""
    from visswarm_fly.mission.bundled import bundled_mission

    if not isinstance(name, str) or not name.strip():
        raise _fail(str(source), "mission", f"must name a mission file, got {quoted(name)}")
    path = source.parent / name
    if path.is_file():
        return path
    if len(Path(name).parts) == 1:
        try:
            return bundled_mission(name)
        except InputError:
            pass
    raise _fail(str(source), "mission", f"no such file {path} or bundled mission {quoted(name)}")


def load_sweep(path: Path, *, seed_count: int | None = None) -> SweepSpec:
    """Read and check a sweep file's form (`seed_count`: the command line's `--seeds`)."""
    source = str(path)
    data: JsonValue = load_yaml(path)
    if not isinstance(data, dict):
        raise _fail(source, "(top level)", f"must be a mapping, got {quoted(data)}")
    unknown = [k for k in data if k not in TOP_KEYS]
    if unknown:
        raise _fail(source, str(unknown[0]), f"unknown key (known: {', '.join(TOP_KEYS)})")
    if "mission" not in data:
        raise _fail(source, "mission", "is required (the base mission)")
    mission = resolve_base(path, data["mission"])
    vary_raw = data.get("vary")
    if not isinstance(vary_raw, dict) or not vary_raw:
        raise _fail(source, "vary", "must map at least one dotted mission key to its values")
    vary = tuple(
        (_check_key(source, "vary", key), _values(source, key, raw))
        for key, raw in vary_raw.items()
    )
    fixed_raw = data.get("set") or {}
    if not isinstance(fixed_raw, dict):
        raise _fail(
            source, "set", f"must map dotted mission keys to values, got {quoted(fixed_raw)}"
        )
    fixed = tuple((_check_key(source, "set", key), value) for key, value in fixed_raw.items())
    twice = set(dict(fixed)).intersection(dict(vary))
    if twice:
        raise _fail(source, f"set.{sorted(twice)[0]}", "is varied too (vary or set, not both)")
    root, seeds = _seeds(source, data.get("seeds"))
    if seed_count is not None:
        seeds = derive_seeds(root, seed_count)
    collect_raw = data.get("collect")
    collect: tuple[str, ...] | None = None
    if collect_raw is not None:
        if (
            not isinstance(collect_raw, list)
            or not collect_raw
            or not all(isinstance(c, str) for c in collect_raw)
        ):
            raise _fail(
                source, "collect", f"must be a list of figure names, got {quoted(collect_raw)}"
            )
        from visswarm_fly.sweep.figures import check_figure_name

        names = tuple(c for c in collect_raw if isinstance(c, str))  # every one, checked above
        for name in names:
            check_figure_name(source, name)
        collect = names
    runs = math.prod(len(v) for _, v in vary) * len(seeds)
    if runs > MAX_RUNS:
        raise _fail(source, "vary", f"{runs} runs (settings × seeds), more than {MAX_RUNS}")
    return SweepSpec(
        source=source, name=path.stem, mission=mission, vary=vary, seeds=seeds,
        seed_root=root, fixed=fixed, collect=collect,
    )


__all__ = ["SweepSpec", "derive_seeds", "load_sweep", "resolve_base"]
