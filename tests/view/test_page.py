"""The replay page of a real simulated run, in a real headless Chromium.

Read back from the page (its `window.replay` hooks read the drawn scene: the instanced
spheres' matrices and colours): as many agents as trajectory.csv has, the slider moving
them to trajectory.csv's positions at that time (within 1 cm), play advancing time, the
3 m violation of agents 1 and 2 at the start highlighted, leaders and followers and the
landing coloured, no console error and no request outside file://.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from tests.view.conftest import DOC_IMAGES, trajectory_at
from visswarm_fly.rundir.layout import TRAJECTORY_COLUMNS
from visswarm_fly.rundir.reading import read_table


def _clean(opened: Any) -> None:
    assert opened.errors == [], opened.errors
    assert opened.refused == [], opened.refused
    assert all(url.startswith("file://") for url in opened.requests), opened.requests


def test_page_loads_without_errors_and_shows_every_agent(
    open_page: Any, sim_page: Path, sim_run: Path
) -> None:
    opened = open_page(sim_page)
    page = opened.page
    ids = sorted({int(i) for i in read_table(sim_run / "trajectory.csv", TRAJECTORY_COLUMNS)[:, 1]})
    assert page.evaluate("replay.count") == len(ids) == 4
    assert page.evaluate("replay.ids") == ids
    assert page.evaluate("replay.instances()") == 4
    assert page.evaluate("replay.shownAgents()") == 4
    assert page.evaluate("document.querySelector('#scene canvas') !== null")
    assert page.locator(".mark.step").count() == 3  # the three fired steps on the timeline
    page.wait_for_timeout(300)  # a few animation frames: errors of the render loop too
    _clean(opened)


def test_the_slider_moves_the_agents_to_the_trajectory(
    open_page: Any, sim_page: Path, sim_run: Path
) -> None:
    opened = open_page(sim_page)
    page = opened.page
    slider = page.locator("#slider")
    box = slider.bounding_box()
    assert box is not None
    for fraction in (0.3, 0.62, 0.9):
        # a real click on the range input (playwright's mouse: the browser's own events)
        page.mouse.click(
            box["x"] + 8 + fraction * (box["width"] - 16), box["y"] + box["height"] / 2
        )
        t = page.evaluate("replay.time()")
        assert abs(t - fraction * 8.0) < 0.3, (fraction, t)
        expected = trajectory_at(sim_run, t)
        assert len(expected) == 4, t
        for agent, where in expected.items():
            drawn = page.evaluate(f"replay.position({agent})")
            assert drawn is not None
            assert np.linalg.norm(np.asarray(drawn) - where) < 0.01, (t, agent, drawn, where)
    _clean(opened)


def test_play_advances_time_and_pause_stops_it(open_page: Any, sim_page: Path) -> None:
    opened = open_page(sim_page)
    page = opened.page
    assert page.evaluate("replay.time()") == 0.0
    # At x1 the 8 s replay leaves 7 s of wall time between the wait and the pause: a
    # replay at its end stops by itself, and a click then would play it again.
    page.click("#play")
    page.wait_for_function("() => replay.time() > 0.5", timeout=60_000)
    page.click("#play")
    assert page.evaluate("replay.playing()") is False
    assert page.evaluate("replay.time() < replay.tEnd"), "the replay ran to its end"
    stopped = page.evaluate("replay.time()")
    page.wait_for_timeout(500)
    assert page.evaluate("replay.time()") == stopped
    page.keyboard.press("Space")  # the keyboard plays too
    page.wait_for_function(f"() => replay.time() > {stopped + 0.5}", timeout=60_000)
    _clean(opened)


def test_a_violation_is_highlighted_and_roles_and_states_coloured(
    open_page: Any, sim_page: Path, sim_run: Path
) -> None:
    opened = open_page(sim_page)
    page = opened.page
    colours = page.evaluate("replay.colours")
    marks = page.locator(".mark.violation")
    assert marks.count() >= 1  # agents 1 and 2 start 2.2 m apart
    marks.last.click()  # (the first is under the step mark at t = 0)
    t = page.evaluate("replay.time()")
    here = trajectory_at(sim_run, t)
    assert np.linalg.norm(here[1] - here[2]) < 3.0, t
    assert sorted(page.evaluate("replay.violating()")) == [1, 2]
    assert page.evaluate("replay.pairLines()") == 1
    assert page.evaluate("replay.colour(1)") == colours["violation"]
    assert page.evaluate("replay.colour(3)") == colours["follower"]
    page.evaluate("replay.seek(2.0)")  # apart by now; 1 and 2 still lead
    assert page.evaluate("replay.violating()") == []
    assert page.evaluate("replay.colour(1)") == colours["leader"]
    assert page.evaluate("replay.colour(2)") == colours["leader"]
    page.evaluate("replay.seek(4.0)")  # 1 released at 3 s
    assert page.evaluate("replay.colour(1)") == colours["follower"]
    assert page.evaluate("replay.colour(2)") == colours["leader"]
    page.evaluate("replay.seek(7.0)")  # everyone lands at 6 s
    assert {page.evaluate(f"replay.colour({i})") for i in range(1, 5)} == {colours["landing"]}
    _clean(opened)


def test_the_top_and_side_presets_and_a_screenshot(
    open_page: Any, sim_page: Path, tmp_path: Path
) -> None:
    """The presets move the camera; the screenshot goes to docs/img when
    VISSWARM_DOC_IMAGES=1 (docs/viewing.md shows it)."""
    opened = open_page(sim_page)
    page = opened.page
    page.click("#view-top")
    page.click("#view-side")
    page.click("#view-3d")
    page.evaluate("replay.seek(0.2)")
    page.wait_for_timeout(200)
    out = DOC_IMAGES if os.environ.get("VISSWARM_DOC_IMAGES") == "1" else tmp_path
    page.screenshot(path=str(out / "replay-test.png"))
    assert (out / "replay-test.png").stat().st_size > 10_000
    _clean(opened)


def test_text_from_the_run_directory_is_shown_as_text_never_as_markup(
    open_page: Any, sim_run: Path, tmp_path: Path
) -> None:
    import json
    import shutil

    from tests.view.conftest import invoke

    hostile = tmp_path / "run"
    shutil.copytree(sim_run, hostile)
    summary = json.loads((hostile / "summary.json").read_text())
    summary["source"] = '<img id="injected" src="x" onerror="window.injected = 1">'
    (hostile / "summary.json").write_text(json.dumps(summary))
    out = tmp_path / "replay.html"
    assert invoke(["view", str(hostile), "-o", str(out)], timeout=120.0).code == 0
    opened = open_page(out)
    page = opened.page
    page.wait_for_timeout(300)
    assert page.evaluate("document.getElementById('injected') === null")
    assert page.evaluate("window.injected === undefined")
    assert summary["source"] in page.locator("#info").inner_text()
