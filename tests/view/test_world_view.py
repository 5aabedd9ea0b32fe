"""The world in view, animate and observe: obstacles and outsiders of a real simulated run.

A run of a mission with a cylinder, a box, a sphere and an outsider crossing from t = 2 s to
6 s: the page's data carries the obstacles and the outsider's place at every frame (its
path's, `core.obstacles.traffic_at`, nan outside it); the page draws them in a real
Chromium (the outsider where its path has it, gone before and after), the GIF shows both
colours, a run without a world has no `world` in its data; `observe` draws the three
classes in their three colours.
"""

from __future__ import annotations

import base64
import gzip
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from tests.cli.invoke import invoke
from visswarm_fly.core.obstacles import traffic_at
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.view.animation import COLOURS
from visswarm_fly.view.payload import payload
from visswarm_fly.view.replay import load_replay, run_world

MISSION = """\
name: view-world
swarm:
  agents: 4
  radius: 0.5
  start:
    positions: [[0.0, 0.0, 10.0], [4.0, 0.0, 10.0], [8.0, 0.0, 10.0], [12.0, 0.0, 10.0]]
world:
  obstacles:
    - cylinder: {center: [0.0, 15.0], radius: 1.0, top: 20.0}
    - box: {min: [10.0, 12.0, 0.0], max: [14.0, 16.0, 8.0]}
    - sphere: {center: [-8.0, 10.0, 10.0], radius: 1.5}
  traffic:
    - id: 101
      radius: 1.0
      path: [[2.0, -20.0, -12.0, 10.0], [6.0, 20.0, -12.0, 10.0]]
sim:
  duration: 8.0
  seed: 0
"""


def _unpack(text: str, dtype: str) -> np.ndarray:
    return np.frombuffer(gzip.decompress(base64.b64decode(text)), dtype=dtype)


@pytest.fixture(scope="module")
def world_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(run directory, mission file) of a real `visswarm-fly sim` of MISSION."""
    base = tmp_path_factory.mktemp("view-world")
    mission = base / "view-world.yaml"
    mission.write_text(MISSION)
    outcome = invoke(["sim", str(mission), "--out", str(base / "run")], timeout=240.0)
    assert outcome.code == 0, outcome
    return base / "run", mission


def test_the_payload_has_the_obstacles_and_the_outsider_on_every_frame(
    world_run: tuple[Path, Path],
) -> None:
    run, mission = world_run
    world, warning = run_world(run, mission)
    assert world is not None and warning is None
    replay = load_replay(run, world=world)
    data = payload(replay)["world"]
    assert data["cylinders"] == [[0.0, 15.0, 1.0, 0.0, 20.0]]
    assert data["boxes"] == [[10.0, 12.0, 0.0, 14.0, 16.0, 8.0]]
    assert data["spheres"] == [[-8.0, 10.0, 10.0, 1.5]]
    assert data["outsider_ids"] == [101] and data["outsider_radii"] == [1.0]
    places = _unpack(data["outsiders"], "<f4").reshape(replay.frames, 1, 3)
    for k in range(replay.frames):
        state = traffic_at(world.traffic, replay.t0 + k * replay.dt)
        if len(state.ids):
            assert places[k, 0] == pytest.approx(state.centres[0], abs=1e-4), k
        else:
            assert np.isnan(places[k, 0]).all(), k
    present = np.isfinite(places[:, 0, 0])
    assert present.any() and not present.all()  # in the world from 2 s to 6 s only


def test_the_run_s_own_mission_yaml_is_read_and_a_broken_one_only_warns(
    world_run: tuple[Path, Path], sim_run: Path, tmp_path: Path
) -> None:
    run, mission = world_run
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    (copy / "mission.yaml").write_text(mission.read_text())
    assert run_world(copy)[0] == load_mission(mission).world
    (copy / "mission.yaml").write_text("name: [broken\n")
    world, warning = run_world(copy)
    assert world is None and warning is not None and "not drawn" in warning
    assert "world" not in payload(load_replay(sim_run))  # no world: the data as before
    assert run_world(sim_run) == (None, None)


def test_the_page_draws_the_obstacles_and_moves_the_outsider(
    open_page: Any, world_run: tuple[Path, Path]
) -> None:
    run, mission = world_run
    out = run.parent / "world.html"
    outcome = invoke(["view", str(run), "--mission", str(mission), "-o", str(out)], timeout=120.0)
    assert outcome.code == 0, outcome
    opened = open_page(out)
    page = opened.page
    assert page.evaluate("replay.world.obstacles()") == {"cylinders": 1, "boxes": 1, "spheres": 1}
    assert page.evaluate("replay.world.outsiderIds") == [101]
    (outsider,) = load_mission(mission).world.traffic  # type: ignore[union-attr]
    page.evaluate("replay.seek(1.0)")
    assert page.evaluate("replay.world.outsider(101)") is None  # not yet in the world
    assert page.evaluate("replay.world.shownOutsiders()") == 0
    for t in (2.5, 4.0, 5.5):
        page.evaluate(f"replay.seek({t})")
        drawn = page.evaluate("replay.world.outsider(101)")
        assert drawn == pytest.approx(outsider.position(t), abs=1e-3), t
    page.evaluate("replay.seek(7.0)")
    assert page.evaluate("replay.world.outsider(101)") is None  # its path has ended
    assert "outsider" in page.locator("#legend").inner_text()
    page.wait_for_timeout(300)
    assert opened.errors == [] and opened.refused == []


def _has(pixels: np.ndarray, colour: str, within: int = 40) -> bool:
    rgb = np.array([int(colour[k : k + 2], 16) for k in (1, 3, 5)])
    return bool((np.abs(pixels[..., :3].astype(int) - rgb).max(axis=-1) <= within).any())


def test_the_animation_shows_obstacles_and_the_outsider(
    world_run: tuple[Path, Path], tmp_path: Path
) -> None:
    run, mission = world_run
    out = tmp_path / "world.gif"
    outcome = invoke(["animate", str(run), "--mission", str(mission), "-o", str(out), "--fps",
                      "2", "--speed", "2"], timeout=240.0)
    assert outcome.code == 0, outcome
    with Image.open(out) as gif:
        gif.seek(4)  # t = 4 s: the outsider mid-path
        pixels = np.asarray(gif.convert("RGB"))
    assert _has(pixels, COLOURS["outsider"])
    # obstacles are drawn see-through (alpha 0.55) over the white axes
    rgb = [int(COLOURS["obstacle"][k : k + 2], 16) for k in (1, 3, 5)]
    blend = "#" + "".join(f"{round(0.55 * c + 0.45 * 255):02x}" for c in rgb)
    assert _has(pixels, blend, within=12)


def test_observe_draws_peers_obstacles_and_outsiders_in_their_colours(tmp_path: Path) -> None:
    from visswarm_fly.observe import CLASS_COLOURS

    out = tmp_path / "semantic.png"
    argv = ["observe", "--neighbour", "4", "0", "0", "--outsider", "0", "5", "0", "1.5",
            "--cylinder", "-5", "0", "1", "-5", "5", "--box", "2", "-8", "-1", "4", "-6", "1",
            "-o", str(out)]
    outcome = invoke(argv, timeout=120.0)
    assert outcome.code == 0, outcome
    pixels = np.asarray(Image.open(out).convert("RGB"))
    for colour in CLASS_COLOURS[1:]:  # peer, obstacle, outsider
        assert _has(pixels, colour, within=3), colour
