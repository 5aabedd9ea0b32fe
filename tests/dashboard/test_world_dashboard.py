"""The dashboard with a mission world: the mission's obstacles and the outsiders the agents
report, in the snapshot's JSON (from a station's own state, `station_snapshot`) and on the
page in a real headless Chromium (`DashboardServer` serving that station's snapshots):
every obstacle a mesh where the mission puts it, every reported outsider a red sphere with
its id, listed nearest first; a world-less mission's snapshot has neither."""

from __future__ import annotations

import asyncio
import json
import os
import threading
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import pytest

from tests.ports import DASHBOARD, free_port_block
from visswarm_fly.dashboard.page import dashboard_page
from visswarm_fly.dashboard.server import DashboardServer, new_token
from visswarm_fly.fadar.messages import OutsiderSeen, Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.ground.operator_requests import CommandResult
from visswarm_fly.ground.snapshot import as_json
from visswarm_fly.ground.station import MissionStation, StationOptions
from visswarm_fly.ground.station_feed import station_snapshot
from visswarm_fly.mission.loader import parse_mission

WORLD = {
    "obstacles": [
        {"cylinder": {"center": [10.0, 5.0], "radius": 0.5, "bottom": 0.0, "top": 12.0}},
        {"box": {"min": [20.0, -4.0, 0.0], "max": [22.0, 4.0, 6.0]}},
        {"sphere": {"center": [0.0, 12.0, 10.0], "radius": 1.5}},
    ],
    "traffic": [{"id": 101, "radius": 2.0, "path": [[0.0, -40.0, 0.0, 10.0]]}],
}
MISSION: dict[str, Any] = {
    "name": "world-dashboard",
    "swarm": {"agents": 3, "radius": 0.5,
              "start": {"positions": [[0, 0, 10], [6, 0, 10], [12, 0, 10]]}},
}
# agent -> the outsiders its status reports: (id, position, distance m)
Reports = dict[int, tuple[tuple[int, tuple[float, float, float], float], ...]]
REPORTS: Reports = {
    1: ((101, (-8.0, 0.0, 10.0), 5.5),),
    2: ((101, (-8.2, 0.0, 10.0), 11.4), (0xABCDE, (6.0, -14.0, 10.0), 13.0)),
    3: (),
}


class _Link:
    """What the station and its snapshot read of a link: fixed statuses and poses."""

    def __init__(self, mission: Any) -> None:
        self.clock = SimpleNamespace(monotonic=lambda: 0.0, time=lambda: 0.0)
        self.pose_listeners: list[Any] = []
        self.status_listeners: list[Any] = []
        self.command_listeners: list[Any] = []
        self.dropped = Counter[str]()
        self.statuses: dict[int, Status] = {}
        self.alive: set[int] = set()
        self._poses = {
            i: Neighbour(i, 1, tuple(p), (0.0, 0.0, 0.0), 0.0, 0.0, 6, "swarm")
            for i, p in zip(mission.agent_ids, mission.swarm.start_positions, strict=True)
        }
        self.poses = SimpleNamespace(dropped=Counter[str](), latest=self._poses.get)

    def report(self, reports: Reports) -> None:
        for agent, seen in reports.items():
            outsiders = tuple(OutsiderSeen(i, p, d) for i, p, d in seen)
            self.statuses[agent] = Status(id=agent, seq=1, stamp=0.0, state="swarm",
                                          in_air=True, armed=True, outsiders=outsiders)

    def fresh_status(self, agent: int, now: float, max_age: float) -> Status | None:
        return self.statuses.get(agent)

    def link_age(self, agent: int, now: float) -> float | None:
        return 0.1


def _station(tmp_path: Path, world: dict[str, Any] | None) -> MissionStation:
    mission = parse_mission(MISSION | ({"world": world} if world else {}), "m.yaml")
    link = _Link(mission)
    link.report(REPORTS)
    options = StationOptions(out_dir=tmp_path / "run")
    return MissionStation(mission, "", cast(Any, link), options, lambda _: None)


def test_the_snapshot_has_the_obstacles_and_the_reported_outsiders(tmp_path: Path) -> None:
    data = json.loads(json.dumps(as_json(station_snapshot(_station(tmp_path, WORLD))),
                                 allow_nan=False))
    assert data["obstacles"] == [
        {"kind": "cylinder", "min": [9.5, 4.5, 0.0], "max": [10.5, 5.5, 12.0], "radius": 0.5},
        {"kind": "box", "min": [20.0, -4.0, 0.0], "max": [22.0, 4.0, 6.0], "radius": None},
        {"kind": "sphere", "min": [-1.5, 10.5, 8.5], "max": [1.5, 13.5, 11.5], "radius": 1.5},
    ]
    # each outsider once, from its nearest report, nearest first; radius: the mission's for
    # 101, the agents' default (1 m, ADS-B carries no size) for one the mission does not name
    assert data["outsiders"] == [
        {"id": 101, "position": [-8.0, 0.0, 10.0], "radius": 2.0, "distance": 5.5, "agent": 1},
        {"id": 0xABCDE, "position": [6.0, -14.0, 10.0], "radius": 1.0, "distance": 13.0,
         "agent": 2},
    ]


def test_without_a_world_the_snapshot_has_neither(tmp_path: Path) -> None:
    data = as_json(station_snapshot(_station(tmp_path, None)))
    assert data["obstacles"] == [] and data["outsiders"] == []


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[str, MissionStation]]:
    """The dashboard of a world station, served on loopback from a thread of its own."""
    station = _station(tmp_path, WORLD)
    server = DashboardServer(
        dashboard_page(), lambda: station_snapshot(station),
        lambda _: CommandResult(False, "not in this test"), station.ids, new_token(),
    )
    loop = asyncio.new_event_loop()
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    port = free_port_block(1, *DASHBOARD)
    url = asyncio.run_coroutine_threadsafe(server.start("127.0.0.1", port), loop).result(30)
    try:
        yield url, station
    finally:
        asyncio.run_coroutine_threadsafe(server.close(), loop).result(30)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(10)
        loop.close()


def test_the_page_draws_the_obstacles_and_the_outsiders(
    served: tuple[str, MissionStation], browser: Any
) -> None:
    url, station = served
    context = browser.new_context(viewport={"width": 1300, "height": 900})
    try:
        page = context.new_page()
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
        page.goto(url)
        page.wait_for_function("() => window.dashboard && window.dashboard.received() > 1",
                               timeout=60_000)
        # obstacles: one mesh each, at the centre of its bounding box (m, ENU)
        drawn = page.evaluate("dashboard.obstacles()")
        assert [(o["kind"], o["position"]) for o in drawn] == [
            ("cylinder", [10.0, 5.0, 6.0]), ("box", [21.0, 0.0, 3.0]),
            ("sphere", [0.0, 12.0, 10.0]),
        ]
        outsiders = page.evaluate("dashboard.outsiders()")
        assert [(o["id"], o["position"], o["radius"]) for o in outsiders] == [
            (101, [-8.0, 0.0, 10.0], 2.0), (0xABCDE, [6.0, -14.0, 10.0], 1.0),
        ]
        listed = page.locator("#outsiders li").all_inner_texts()
        assert listed == ["101: 5.5 m from agent 1", f"{0xABCDE}: 13.0 m from agent 2"]
        assert page.locator("#outsiders-box").is_visible()
        # an outsider nobody reports any longer leaves the picture and the list
        link = cast(Any, station.link)
        link.report({1: (), 2: ((101, (-4.0, 0.0, 10.0), 9.0),)})
        page.wait_for_function("() => dashboard.outsiders().length === 1", timeout=30_000)
        assert page.evaluate("dashboard.outsiders()")[0]["position"] == [-4.0, 0.0, 10.0]
        page.wait_for_function(
            "() => document.querySelector('#outsiders').textContent.includes('9.0 m')",
            timeout=30_000,
        )
        assert page.locator("#outsiders li").all_inner_texts() == ["101: 9.0 m from agent 2"]
        assert len(page.evaluate("dashboard.obstacles()")) == 3  # fixed: still there
        assert errors == []
        if shot := os.environ.get("VISSWARM_WORLD_DASHBOARD_SHOT"):  # to look at it
            page.screenshot(path=shot)
    finally:
        context.close()
