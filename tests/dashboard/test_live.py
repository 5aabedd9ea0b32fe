"""The live dashboard of a real 3-agent flight (SITL, agents, `mission run --dashboard`,
all real processes on loopback, --insecure) in a real headless Chromium.

Requests without the run's token are refused (401; a wrong one 403) and reach nobody; the
page with the token shows every agent in its table and its 3-D view; the table's states
follow the agents' own statuses (read by an independent Zenoh observer); a `hold` button
press holds agent 1, a `land all` press lands everyone: the vehicles, read from the SITL
itself, are down and disarmed, and the ground station ends with status 0.
"""

from __future__ import annotations

import json
import os
import re
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pytest

from tests.ports import DASHBOARD, DASHBOARD_FLIGHT, free_port_block
from tests.rehearsal.flight import fault_mission
from tests.view.conftest import DOC_IMAGES
from visswarm_fly.launch.local_flight import FlightPlan, LocalFlight
from visswarm_fly.view.replay import load_replay

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(600)]


class DashboardFlight(LocalFlight):
    """A fault-test flight whose ground station serves the dashboard on `port`."""

    def __init__(self, root: Path, plan: FlightPlan, port: int) -> None:
        super().__init__(root, plan)
        self.port = port

    def _start(self, part: str, argv: list[str]) -> None:
        if part == "ground":
            argv = [*argv, "--dashboard", f"127.0.0.1:{self.port}"]
        super()._start(part, argv)

    def dashboard_url(self, timeout: float = 60.0) -> str:
        log = self.logs / "ground.log"
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            text = log.read_text(errors="replace") if log.exists() else ""
            found = re.search(r"dashboard: (http://\S+)", text)
            if found:
                return found.group(1)
            assert self.children["ground"].running, text
            time.sleep(0.2)
        raise AssertionError(f"no dashboard URL in {log}")


def _status(url: str, data: bytes | None = None, headers: dict[str, str] | None = None) -> int:
    request = urllib.request.Request(url, data=data, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return int(response.status)
    except urllib.error.HTTPError as error:
        return int(error.code)


def _table_states(page: Any) -> dict[int, str]:
    rows = page.evaluate(
        "() => [...document.querySelectorAll('#agents tbody tr')]"
        ".map(r => [Number(r.dataset.agent), r.children[1].textContent])"
    )
    return {int(a): str(s) for a, s in rows}


def _mission() -> dict[str, Any]:
    """The fault tests' mission with its steps late: the buttons come first."""
    mission = fault_mission(3, "dashboard")
    mission["steps"][1]["at"] = 60.0  # after the hold at 0 s: the shared target
    mission["steps"][2]["until"]["timeout"] = 60.0
    mission["sim"]["duration"] = 120.0
    return mission


def test_the_dashboard_of_a_real_flight(tmp_path: Path, browser: Any) -> None:
    port = free_port_block(1, *DASHBOARD)
    # Its flight's ports clear of lane A's launched flights (tests/lanes.py: lane D)
    plan = FlightPlan("dashboard", _mission(), ports=DASHBOARD_FLIGHT)
    flight = DashboardFlight(tmp_path / "flight", plan, port)
    try:
        flight.start()
        url = flight.dashboard_url()
        base, token = url.split("/?token=")
        assert base == f"http://127.0.0.1:{port}" and len(token) >= 20
        url_file = flight.run_dir / "dashboard.url"  # for a terminal, whose table redraws
        assert url_file.read_text().strip() == url
        assert url_file.stat().st_mode & 0o777 == 0o600

        # without the token (or with a wrong one): refused, and nothing reaches the swarm
        body = json.dumps({"action": "land", "agent": "all"}).encode()
        assert _status(f"{base}/") == 401
        assert _status(f"{base}/?token=wrong") == 403
        assert _status(f"{base}/api/snapshot") == 401
        assert _status(f"{base}/api/command", body, {"Content-Type": "application/json"}) == 401
        assert _status(f"{base}/api/command", body, {"X-Dashboard-Token": "x" * 22}) == 403
        with_token = {"X-Dashboard-Token": token, "Content-Type": "application/json"}
        assert _status(f"{base}/api/command", b'{"action": "explode"}', with_token) == 400

        context = browser.new_context(viewport={"width": 1300, "height": 900})
        page = context.new_page()
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
        page.goto(url)
        page.wait_for_function("() => window.dashboard && window.dashboard.received() > 3",
                               timeout=60_000)
        assert page.locator("#agents tbody tr").count() == 3
        assert page.evaluate("dashboard.count()") == 3

        flight.wait_swarming()
        observer = flight.observer
        assert observer is not None
        page.wait_for_function(
            "() => [...document.querySelectorAll('#agents tbody tr')]"
            ".every(r => r.children[1].textContent === 'swarm')", timeout=30_000)
        for agent, state in _table_states(page).items():
            seen = observer.latest(agent)
            assert seen is not None and seen.status.state == state == "swarm"
        # the 10 Hz push: several snapshots a second
        before = page.evaluate("dashboard.received()")
        page.wait_for_timeout(5000)  # pushed every 0.1 s: 10 in 5 s even on a starved machine
        assert page.evaluate("dashboard.received()") - before >= 10
        assert "steps" in page.locator("aside").inner_text().lower()

        page.click("#agents tr[data-agent='1'] button[data-action='hold']")
        page.wait_for_function(
            "() => document.querySelector(\"#agents tr[data-agent='1']\").children[1]"
            ".textContent === 'hold'", timeout=30_000)
        observer.wait_for(1, lambda s: s.state == "hold", 10.0, "hold")
        if os.environ.get("VISSWARM_DOC_IMAGES") == "1":
            page.screenshot(path=str(DOC_IMAGES / "dashboard.png"))

        page.click("#all-buttons button[data-action='land']")
        page.wait_for_function(
            "() => [...document.querySelectorAll('#agents tbody tr')]"
            ".every(r => ['landing', 'idle'].includes(r.children[1].textContent))",
            timeout=60_000)
        assert errors == [], errors
        context.close()
        report = flight.finish(timeout=180.0)
    finally:
        flight.close()
    assert report.exit_codes["ground"] == 0, report.logs
    assert not (flight.run_dir / "dashboard.url").exists()  # the token is dead: removed
    for agent, vehicle in report.vehicles.items():
        assert vehicle is not None and vehicle.landed and not vehicle.armed, (agent, vehicle)
    record = (report.summary or {}).get("commands", [])
    lands = [e for e in record if e["kind"] == "land" and e["own"]]
    assert lands and all(e["t"] is not None for e in lands)  # ours, sent in the mission
    assert not report.tracebacks, report.tracebacks

    # the flight's replay shows agent 1's hold and everyone's landing (the flight record)
    replay = load_replay(flight.run_dir)
    states = {(c.agent, c.value) for c in replay.states}
    assert (1, "hold") in states and {(k, "landing") for k in (1, 2, 3)} <= states
