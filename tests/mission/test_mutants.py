"""Seeded mutants of the bundled missions: every one is refused with one short line (exit 2)
or accepted as a flyable mission (finite, bounded numbers), each within a time bound,
all within a memory bound.

Mutations: a key deleted or given twice, a value's type swapped, huge/negative/non-finite
numbers, bad encodings, deep nesting, aliases (and alias bombs), truncation, byte flips.
Every mutant goes through the loader and the simulator's cost check in-process; every
refused one also through `visswarm-fly sim` (it fails before simulating); a few accepted
ones are simulated for 0.2 s.
"""

from __future__ import annotations

import dataclasses
import math
import random
import resource
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.cli.invoke import assert_refused, invoke, time_bound
from visswarm_fly.errors import InputError
from visswarm_fly.mission.cost import check_cost
from visswarm_fly.mission.loader import load_mission

REPO = Path(__file__).resolve().parents[2]
MISSIONS = sorted((REPO / "mission").glob("*.yaml"))
SEED = 15
MUTANTS_PER_MISSION = 30
CASE_SECONDS = 20.0  # generous: a busy 2-core machine
MEMORY_GROWTH_KB = 1_000_000  # peak RSS may grow by at most ~1 GB over all mutants

BAD_VALUES: list[Any] = [
    "text", [], {}, True, None, [1, 2], {"a": 1}, 1e308, -1e308, 10**30, 2**40, -1, 0,
    float("nan"), float("inf"), float("-inf"), 1e-300, "1e3", [[[[1]]]], 0.1,
]


def _paths(data: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path into nested dicts and lists."""
    found = []
    if isinstance(data, dict):
        for key, value in data.items():
            found.append((*prefix, key))
            found.extend(_paths(value, (*prefix, key)))
    elif isinstance(data, list):
        for k, value in enumerate(data):
            found.append((*prefix, k))
            found.extend(_paths(value, (*prefix, k)))
    return found


def _parent(data: Any, path: tuple[Any, ...]) -> Any:
    for part in path[:-1]:
        data = data[part]
    return data


def _structural(data: Any, rng: random.Random) -> str:
    paths = _paths(data)
    path = rng.choice(paths)
    parent = _parent(data, path)
    how = rng.randrange(5)
    if how == 0:
        del parent[path[-1]]
    elif how == 1:
        parent[path[-1]] = rng.choice(BAD_VALUES)
    elif how == 2:
        value = parent[path[-1]]
        if isinstance(value, int | float) and not isinstance(value, bool):
            parent[path[-1]] = rng.choice([-value, value * 1e300, value + 1e15, -abs(value) - 1])
        else:
            parent[path[-1]] = rng.choice(BAD_VALUES)
    elif how == 3:
        nested: Any = 1
        for _ in range(rng.choice([60, 500, 3000])):
            nested = [nested]
        parent[path[-1]] = nested
    else:
        parent[path[-1]] = [parent[path[-1]]] * rng.choice([2, 3])
    try:
        return yaml.safe_dump(data, sort_keys=False)
    except RecursionError:
        return "a: " + "[" * 3000 + "]" * 3000 + "\n"


def _textual(text: str, rng: random.Random) -> bytes:
    lines = text.splitlines(keepends=True)
    how = rng.randrange(7)
    if how == 0:  # a key given twice
        k = rng.randrange(len(lines))
        lines.insert(k, lines[k])
        return "".join(lines).encode()
    if how == 1:  # bad encodings
        raw = text.encode()
        k = rng.randrange(len(raw))
        return rng.choice([raw[:k] + b"\xff\xfe" + raw[k:], text.encode("utf-16"),
                           raw.replace(b"e", b"\xe9", 3)])
    if how == 2:  # truncated
        return text.encode()[: rng.randrange(len(text))]
    if how == 3:  # a flipped byte
        flipped = bytearray(text.encode())
        flipped[rng.randrange(len(flipped))] ^= 1 << rng.randrange(8)
        return bytes(flipped)
    if how == 4:  # an alias bomb in front
        levels, width = rng.choice([(4, 10), (8, 10), (12, 4)])
        bomb = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
            f"a{k + 1}: &a{k + 1} [{', '.join([f'*a{k}'] * width)}]\n" for k in range(levels)
        )
        return (bomb + text).encode()
    if how == 5:  # unhashable keys and odd tags
        head = rng.choice(["? [1, 2]\n: 3\n", "? {a: 1}\n: 2\n",
                           "x: !!python/object:os.system ls\n", "y: !!binary aGVsbG8=\n",
                           "z: 0x" + "f" * 100 + "\n"])
        return (head + text).encode()
    tail = rng.choice(["swarm: {}\n", "name: [a\n", "\t\n"])
    return (text + "\n" * rng.randrange(3) + tail).encode()


def _numbers(value: Any) -> list[float]:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return [n for f in dataclasses.fields(value) for n in _numbers(getattr(value, f.name))]
    if isinstance(value, tuple | list):
        return [n for v in value for n in _numbers(v)]
    if isinstance(value, bool) or not isinstance(value, int | float):
        return []
    return [float(value)]


def _mutants() -> list[tuple[str, bytes]]:
    rng = random.Random(SEED)
    cases = []
    for path in MISSIONS:
        text = path.read_text()
        for k in range(MUTANTS_PER_MISSION):
            if k % 2:
                content = _textual(text, rng)
            else:
                content = _structural(yaml.safe_load(text), rng).encode()
            cases.append((f"{path.stem}-{k}", content))
    return cases


MUTANTS = _mutants()


def test_there_are_a_few_hundred_mutants() -> None:
    assert len(MUTANTS) >= 300


@pytest.mark.timeout(600)
def test_every_mutant_is_refused_in_one_line_or_flyable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    start_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    accepted: list[Path] = []
    refused = 0
    failures: list[str] = []
    for name, content in MUTANTS:
        path = tmp_path / f"{name}.yaml"
        path.write_bytes(content)
        begin = time.monotonic()
        try:
            with time_bound(CASE_SECONDS):
                mission = load_mission(path)
                check_cost(mission)
        except InputError as error:
            refused += 1
            message = str(error)
            if "\n" in message or len(message) > 300:
                failures.append(f"{name}: message {message[:200]!r}...")
            outcome = invoke(["sim", str(path), "--out", str(tmp_path / "out" / name)])
            try:
                assert_refused(outcome, [name])
            except AssertionError as failure:
                failures.append(f"{name}: {failure}")
        else:
            numbers = _numbers(mission)
            if not all(math.isfinite(n) and abs(n) <= 1e6 for n in numbers):
                failures.append(f"{name}: accepted with a non-finite or absurd number")
            accepted.append(path)
        if time.monotonic() - begin > CASE_SECONDS:
            failures.append(f"{name}: took {time.monotonic() - begin:.1f} s")
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - start_rss
    assert not failures, "\n".join(failures[:20])
    assert grown < MEMORY_GROWTH_KB, f"peak memory grew by {grown} kB"
    assert refused > len(MUTANTS) // 3  # the mutations do break most files
    # A few accepted mutants really fly (0.2 s): accepted means the simulator takes it.
    for path in accepted[:: max(1, len(accepted) // 4)][:4]:
        outcome = invoke(["sim", str(path), "--duration", "0.2", "--out",
                          str(tmp_path / "flown" / path.stem)], timeout=120.0)
        assert outcome.code == 0, (path.name, outcome)
