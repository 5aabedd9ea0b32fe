"""The live table's text: one row per agent with its state, position, neighbours, link age."""

from __future__ import annotations

from visswarm_fly.fadar.messages import Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.ground.status_table import HEADER, agent_row, render


def test_rows_and_table() -> None:
    status = Status(id=3, seq=1, stamp=1.0, state="swarm", flight_mode="OFFBOARD", armed=True,
                    in_air=True, neighbours={1: 0.1, 2: 0.2}, dropped={"pose.invalid": 4},
                    last_error="geofence")
    pose = Neighbour(3, 1, (12.25, -3.5, 10.0), (0.0, 0.0, 0.0), 1.0, 1.0, 6)
    row = agent_row(3, status, pose, 0.25)
    assert row.split() == ["3", "swarm", "OFFBOARD", "yes", "yes", "12.2", "-3.5", "10.0",
                           "2", "0.2", "4", "geofence"]
    assert agent_row(4, None, None, None).split() == ["4", "?", "-", "-", "-", "-", "-", "-",
                                                      "no", "status"]
    table = render("title", [row], 5.5, 0.25, [1.0, 2.0, 3.0])
    lines = table.splitlines()
    assert lines[0] == "title" and lines[2] == HEADER and lines[3] == row
    assert "dmin 5.5 m" in lines[1] and "0.25 m/s" in lines[1] and "(1.0, 2.0, 3.0)" in lines[1]
    assert "dmin - m" in render("t", [], None, None, None)


def test_an_agent_in_failsafe_shows_its_reason_and_the_way_back() -> None:
    reason = "offboard lost: the autopilot holds (RC mode switch or PX4 failsafe)"
    status = Status(id=2, seq=1, stamp=1.0, state="failsafe", flight_mode="HOLD", armed=True,
                    in_air=True, last_error=reason)
    row = agent_row(2, status, None, 0.5)
    assert row.split()[1] == "failsafe"
    assert row.endswith(f"{reason} (mission resume 2)")
