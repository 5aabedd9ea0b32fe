"""The replay tests' parts: a small real simulated run, and a real headless Chromium.

The browser is Debian's chromium (/usr/bin/chromium, `make test` installs it when missing)
driven by the playwright package; playwright's own browser download is never used. A
machine without it fails these tests (they do not skip): the page is what they test.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.cli.invoke import invoke
from visswarm_fly.rundir.layout import TRAJECTORY_COLUMNS
from visswarm_fly.rundir.reading import read_table

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]
DOC_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "img"

# Four agents; 1 and 2 start 2.2 m apart (closer than the 3 m safety distance: the
# repulsion pushes them apart within a few seconds). 1 and 2 lead from t = 0, 1 is
# released at 3 s, everyone lands at 6 s.
MISSION = """\
name: view-test
swarm:
  agents: 4
  radius: 0.5
  start:
    positions: [[0.0, 0.0, 10.0], [2.2, 0.0, 10.0], [8.0, 0.0, 10.0], [14.0, 0.0, 10.0]]
sim:
  duration: 8.0
  seed: 0
steps:
  - at: 0.0
    name: leaders go
    target: {agents: [1, 2], position: [10.0, 10.0, 10.0]}
  - at: 3.0
    name: release 1
    release: {agents: [1]}
  - at: 6.0
    name: land
    land: {agents: all}
"""


@pytest.fixture(scope="session")
def sim_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run directory of a real `visswarm-fly sim` of MISSION (8 s, 4 agents)."""
    base = tmp_path_factory.mktemp("view-sim")
    mission = base / "view-test.yaml"
    mission.write_text(MISSION)
    outcome = invoke(["sim", str(mission), "--out", str(base / "run")], timeout=240.0)
    assert outcome.code == 0, outcome
    return base / "run"


@pytest.fixture(scope="session")
def sim_page(sim_run: Path) -> Path:
    """The replay page of `sim_run`, written by `visswarm-fly view`."""
    out = sim_run.parent / "replay.html"
    outcome = invoke(["view", str(sim_run), "-o", str(out)], timeout=120.0)
    assert outcome.code == 0, outcome
    return out


def trajectory_at(run_dir: Path, t: float) -> dict[int, np.ndarray]:
    """Each agent's position in trajectory.csv at time `t` (s, a row's time within 1 ms)."""
    rows = read_table(run_dir / "trajectory.csv", TRAJECTORY_COLUMNS)
    here = rows[np.abs(rows[:, 0] - t) < 1e-3]
    return {int(r[1]): r[2:5] for r in here}


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """Chromium for one test module. Not longer: playwright's sync API keeps an asyncio
    loop running on this thread while it is open, and other tests' asyncio.run would fail."""
    if not os.access(CHROMIUM, os.X_OK):
        pytest.fail(f"{CHROMIUM} is missing: `make test` installs Debian's chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


@dataclass
class OpenPage:
    """A page in its own browser context, with what it said and asked for."""

    page: Any
    errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)  # every URL it requested
    refused: list[str] = field(default_factory=list)  # requests outside file:// (aborted)


@pytest.fixture
def open_page(browser: Any) -> Iterator[Any]:
    """open_page(path, ready=True) -> OpenPage: the page of `path` (file://), every console
    error and uncaught exception collected, every request outside file:// refused."""
    contexts: list[Any] = []

    def opener(
        path: Path, width: int = 1200, height: int = 800, timeout_ms: int = 90_000
    ) -> OpenPage:
        context = browser.new_context(viewport={"width": width, "height": height})
        contexts.append(context)
        page = context.new_page()
        opened = OpenPage(page)
        page.on("console", lambda m: opened.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: opened.errors.append(f"uncaught: {e}"))
        page.on("request", lambda r: opened.requests.append(r.url))

        def route(route: Any) -> None:
            if route.request.url.startswith("file://"):
                route.continue_()
            else:
                opened.refused.append(route.request.url)
                route.abort()

        context.route("**/*", route)
        page.goto(path.resolve().as_uri())
        page.wait_for_function("() => window.replay && window.replay.ready", timeout=timeout_ms)
        return opened

    yield opener
    for context in contexts:
        context.close()
