"""Files no mission should be: each refused in one short line naming the file, fast, and
physically impossible starts refused with the reason."""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from visswarm_fly.errors import InputError, one_line, quoted
from visswarm_fly.mission.loader import MissionError, load_mission, parse_mission
from visswarm_fly.yaml_file import MAX_FILE_BYTES, parse_yaml

BASE: dict[str, Any] = {
    "name": "hostile",
    "swarm": {
        "agents": 4,
        "radius": 0.5,
        "start": {"grid": {"shape": [2, 2, 1], "spacing": 6.0, "center": [0.0, 0.0, 10.0]}},
    },
}


def _data(**changes: Any) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        keys = dotted.split("__")
        target = data
        for key in keys[:-1]:
            target = target.setdefault(key, {})
        target[keys[-1]] = value
    return data


def _refused(path: Path, needle: str) -> str:
    start = time.monotonic()
    with pytest.raises(MissionError) as caught:
        load_mission(path)
    message = str(caught.value)
    assert time.monotonic() - start < 10.0
    assert "\n" not in message and len(message) <= 300, message
    assert message.startswith(f"{path}: ") and needle in message, message
    return message


@pytest.mark.parametrize(("content", "needle"), [
    ("name: caf\xe9\n".encode("latin-1"), "not UTF-8"),
    ("a: " + "[" * 2000 + "]" * 2000 + "\n", "nested deeper than 50"),
    ("".join("  " * k + f"k{k}:\n" for k in range(200)), "nested deeper than 50"),
    ("? [1, 2]\n: 3\n", "a key must be a plain name"),
    ("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + k)}: &{chr(98 + k)} [{', '.join([f'*{chr(97 + k)}'] * 10)}]\n"
        for k in range(8)), "after expanding aliases"),
    ("a: &a x\n" + "".join(f"b{k}: *a\n" for k in range(1500)), "more than 1000 aliases"),
    ("swarm: {agents: " + "9" * 5000 + "}\n", "more than 40 digits"),
    ("# pad\n" * (MAX_FILE_BYTES // 6 + 1), "larger than 1000 kB"),
    ("name: a\nname: b\n", "duplicate key 'name'"),
    ("x: !!python/object/apply:os.system [ls]\n", "not valid YAML"),
])
def test_hostile_file_is_one_short_line(tmp_path: Path, content: str | bytes, needle: str) -> None:
    path = tmp_path / "m.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    _refused(path, needle)


def test_a_long_value_is_quoted_short(tmp_path: Path) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(_data(controller={"response": "x" * 100_000})))
    message = _refused(path, "controller.response")
    assert len(message) < 250


@pytest.mark.parametrize(("changes", "needle"), [
    ({"swarm__start": {"positions": [[0, 0, 10], [0, 0, 10], [6, 0, 10], [12, 0, 10]]}},
     "agents 1 and 2 start 0 m apart"),
    ({"swarm__start__grid__spacing": 0.1}, "closer than two radii (1 m"),
    ({"swarm__radius": 10.0}, "closer than two radii (20 m"),
    ({"swarm__start__grid__center": [0, 0, -5]}, "below the ground"),
    ({"swarm__start": {"positions": [[0, 0, 10], [6, 0, 10], [12, 0, 10], [1e300, 0, 10]]}},
     "at most 1e+06"),
    ({"swarm__start__grid__spacing": 1e308}, "swarm.start.grid.spacing"),
    ({"swarm__start__grid": {"shape": [4, 1, 1], "spacing": 9e5}},
     "more than 1e+06 m from the origin"),
    ({"swarm__start__jitter": 1e308}, "swarm.start.jitter"),
    ({"controller": {"walls": {"min": [-1, -1, 0], "max": [1, 1, 20]}}}, "outside the walls"),
    ({"flight": {"geofence": {"radius": 2.0, "ceiling": 30.0}}}, "outside the geofence"),
    ({"flight": {"geofence": {"min": [-50, -50, 0], "max": [50, 50, 5]}}}, "outside the geofence"),
    ({"observation": {"resolution": [2**40, 2**40]}}, "observation.resolution"),
    ({"sim": {"physics_hz": 999999990}}, "sim.physics_hz"),
    ({"sim": {"duration": float("inf")}}, "sim.duration"),
    ({"sim": {"duration": 1e308}}, "sim.duration"),
    ({"swarm__agents": 10**6}, "swarm.agents"),
])
def test_impossible_or_absurd_missions_are_refused(changes: dict[str, Any], needle: str) -> None:
    with pytest.raises(MissionError) as caught:
        parse_mission(_data(**changes), "m.yaml")
    assert needle in str(caught.value), str(caught.value)


def test_a_huge_direction_is_normalised_without_overflow() -> None:
    data = _data(steps=[{"at": 1.0, "target": {"agents": "all", "direction": [1e155, 1e155, 0]}}])
    with pytest.raises(MissionError, match="at most 1e"):  # magnitudes are bounded first
        parse_mission(data, "m.yaml")
    data["steps"][0]["target"]["direction"] = [9e5, 9e5, 0.0]
    direction = parse_mission(data, "m.yaml").steps[0].action.direction  # type: ignore[union-attr]
    assert direction == pytest.approx((2**-0.5, 2**-0.5, 0.0))


def test_bounded_helpers() -> None:
    assert one_line("a\nb\n" + "c" * 1000, 50).endswith("...") and "\n" not in one_line("a\nb")
    assert len(quoted(list(range(10**6)))) <= 60
    assert len(quoted(10**5000)) <= 60  # its repr would raise (int digit limit)
    with pytest.raises(InputError, match="duplicate key"):
        parse_yaml("a: 1\na: 2\n", "x")
    assert parse_yaml("a: &x [1, 2]\nb: *x\n", "x") == {"a": [1, 2], "b": [1, 2]}


def test_every_bundled_mission_still_loads() -> None:
    for path in sorted((Path(__file__).resolve().parents[2] / "mission").glob("*.yaml")):
        assert load_mission(path).swarm.agents >= 1
