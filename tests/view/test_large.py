"""The replay page of 1000 agents x 120 s stays small enough to load and play.

The run directory is synthetic (tests/view/synthetic.py, written by the real RunWriter at
10 Hz): a real 1000-agent simulation of 120 s takes far too long for CI. The page keeps
10 Hz whatever the recording's rate, so its size does not depend on that choice.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.cli.invoke import invoke
from tests.view.synthetic import write_large_run

pytestmark = [pytest.mark.slow]

MAX_PAGE_BYTES = 8_000_000  # measured 5.0 MB (three.js 0.77 MB of it)


def test_a_thousand_agents_for_two_minutes(tmp_path: Path, open_page: Any) -> None:
    run = write_large_run(tmp_path / "large")
    out = tmp_path / "large.html"
    outcome = invoke(["view", str(run), "-o", str(out)], timeout=280.0)
    assert outcome.code == 0, outcome
    size = out.stat().st_size
    assert 1_000_000 < size < MAX_PAGE_BYTES, size
    opened = open_page(out, timeout_ms=240_000)
    page = opened.page
    assert page.evaluate("replay.count") == 1000
    assert page.evaluate("replay.shownAgents()") == 1000
    assert page.evaluate("replay.tEnd") == pytest.approx(120.0)
    page.select_option("#speed", "16")
    page.click("#play")
    page.wait_for_function("() => replay.time() > 5.0", timeout=240_000)
    assert opened.errors == [] and opened.refused == []
