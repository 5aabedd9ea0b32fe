"""A land or abort for all from another process ends the mission at the station, whether
or not the flight record still had room for it (the record is bounded against floods)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import pytest

from tests.ground.quiet_link import QuietLink
from visswarm_fly.fadar.messages import Command
from visswarm_fly.ground.record import MAX_ENTRIES
from visswarm_fly.ground.station import MissionStation, StationOptions
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.orders import Hold, order_of

WALL = 1.7e9  # unix s


def _station(tmp_path: Path) -> tuple[MissionStation, QuietLink, list[str]]:
    mission = parse_mission(
        {"name": "f", "swarm": {"agents": 2, "radius": 0.5,
                                "start": {"positions": [[0, 0, 10], [6, 0, 10]]}}},
        "f.yaml",
    )
    link = QuietLink(WALL)
    said: list[str] = []
    station = MissionStation(mission, "name: f\n", cast(Any, link), StationOptions(
        out_dir=tmp_path / "run"), said.append)
    return station, link, said


@pytest.mark.parametrize("full", [False, True], ids=["room", "record-full"])
@pytest.mark.parametrize("kind", ["land", "abort"])
def test_a_land_for_all_from_another_process_ends_the_mission(
    tmp_path: Path, kind: str, full: bool
) -> None:
    station, link, said = _station(tmp_path)
    (hear,) = link.command_listeners
    if full:
        for seq in range(MAX_ENTRIES):
            hear(Command(seq=seq, stamp=WALL, sender="ground", target=1, order=Hold()), True)
        assert len(station.record.entries) == MAX_ENTRIES
    foreign = Command(seq=10_000, stamp=WALL, sender="cli", target="all", order=order_of(kind))
    hear(foreign, False)
    assert station.landing and station.state.paused
    assert station.ending == f"{kind} for all from cli: the mission ends"
    assert station.ending in said
