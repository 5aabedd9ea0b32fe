"""Outsiders heard over ADS-B (`agent.outsiders`): geodesy, never a peer, stale, compensated."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from visswarm_fly.agent.outsiders import (
    MAX_OUTSIDERS,
    STALE_AFTER,
    AdsbReport,
    OutsiderChange,
    OutsiderTable,
    drawn_outsiders,
    report_of,
    velocity_enu,
)
from visswarm_fly.fadar.geodesy import enu_to_geodetic, geodetic_to_enu
from visswarm_fly.mission.schema import Origin
from visswarm_fly.mission.world import DEFAULT_RADIUS, outsider_radius

ORIGIN = Origin(50.0764, 14.4180, 300.0)
SWARM = (1, 2, 3)


def report(icao: int, enu: tuple[float, float, float], heading: float = 90.0,
           speed: float = 4.0, climb: float = 0.0, tslc: int = 0) -> AdsbReport:
    lat, lon, alt = (float(x) for x in enu_to_geodetic(np.array(enu), ORIGIN))
    return AdsbReport(icao, lat, lon, alt, heading, speed, climb, tslc, 14, f"OUT{icao}")


def test_a_report_lands_in_the_missions_enu_with_its_velocity() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    o = table.offer(report(101, (12.0, -30.0, 15.0), heading=90.0, speed=4.0, climb=0.5), 10.0)
    assert o is not None and o.id == 101
    assert o.position == pytest.approx((12.0, -30.0, 15.0), abs=1e-6)
    assert o.velocity == pytest.approx((4.0, 0.0, 0.5), abs=1e-12)
    assert (o.stamp, o.received, o.callsign, o.emitter_type) == (10.0, 10.0, "OUT101", 14)
    assert [x.id for x in table.current(10.5)] == [101]


def test_the_same_geodesy_as_a_peers_position() -> None:
    # a peer's GLOBAL_POSITION_INT goes through fadar.geodesy.geodetic_to_enu: so does this
    table = OutsiderTable(ORIGIN)
    r = report(300, (250.0, 180.0, 40.0))
    o = table.offer(r, 0.0)
    assert o is not None
    peer = geodetic_to_enu(r.latitude_deg, r.longitude_deg, r.absolute_altitude_m, ORIGIN)
    assert o.position == tuple(float(x) for x in peer.reshape(3))


@pytest.mark.parametrize(
    ("heading", "expected"),
    [(0.0, (0.0, 1.0)), (90.0, (1.0, 0.0)), (180.0, (0.0, -1.0)), (270.0, (-1.0, 0.0))],
)
def test_course_over_ground_is_clockwise_from_north(
    heading: float, expected: tuple[float, float]
) -> None:
    e, n, u = velocity_enu(heading, 2.0, -1.0)
    assert (e, n) == pytest.approx((2 * expected[0], 2 * expected[1]), abs=1e-12) and u == -1.0


def test_a_swarm_id_is_never_an_outsider() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    for agent in SWARM:
        assert table.offer(report(agent, (0.0, 0.0, 10.0)), 1.0) is None
    assert table.ignored_swarm == 3 and table.current(1.0) == () and table.changes() == []
    assert table.offer(report(4, (0.0, 0.0, 10.0)), 1.0) is not None  # 4 is not of the swarm


def test_impossible_reports_are_ignored_and_counted() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    good = report(101, (0.0, 0.0, 10.0))
    for bad in (good._replace(latitude_deg=math.nan), good._replace(longitude_deg=200.0),
                good._replace(horizontal_velocity_m_s=-1.0),
                good._replace(vertical_velocity_m_s=math.inf),
                good._replace(absolute_altitude_m=1e6), good._replace(icao_address=0)):
        assert table.offer(bad, 0.0) is None
    assert table.ignored_invalid == 6 and table.current(0.0) == ()


def test_stale_outsiders_go_and_come_back_as_new() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    table.offer(report(101, (0.0, 0.0, 10.0)), 0.0)
    table.offer(report(102, (5.0, 0.0, 10.0)), 2.0)
    assert [o.id for o in table.current(STALE_AFTER)] == [101, 102]  # exactly at the limit
    assert [o.id for o in table.current(STALE_AFTER + 0.01)] == [102]
    table.offer(report(101, (1.0, 0.0, 10.0)), 4.0)
    changes = table.changes()
    assert [(c.what, c.outsider.id, c.at) for c in changes] == [
        ("heard", 101, 0.0), ("heard", 102, 2.0), ("gone", 101, STALE_AFTER + 0.01),
        ("heard", 101, 4.0),
    ]
    assert table.changes() == []  # each change once
    assert changes[2].fields()["age"] == pytest.approx(STALE_AFTER + 0.01)


def test_tslc_dates_the_report_back_and_an_old_one_is_not_taken() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    o = table.offer(report(101, (0.0, 0.0, 10.0), tslc=2), 10.0)
    assert o is not None and o.stamp == 8.0 and o.received == 10.0
    assert table.current(11.01) == ()  # 3.01 s after the report was taken
    assert table.offer(report(102, (0.0, 0.0, 10.0), tslc=4), 10.0) is None
    assert table.ignored_stale == 1


def test_a_late_older_report_changes_nothing() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    table.offer(report(101, (0.0, 0.0, 10.0)), 5.0)
    late = table.offer(report(101, (9.0, 0.0, 10.0), tslc=2), 6.0)  # taken at 4.0
    assert late is not None and late.position == pytest.approx((0.0, 0.0, 10.0), abs=1e-6)


def test_the_table_is_bounded() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    for k in range(MAX_OUTSIDERS + 5):
        table.offer(report(100 + k, (float(k), 0.0, 10.0)), 0.0)
    assert len(table.current(0.0)) == MAX_OUTSIDERS and table.ignored_full == 5


def test_changes_reach_the_hook_as_they_happen() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    seen: list[OutsiderChange] = []
    table.on_change = seen.append
    table.offer(report(101, (0.0, 0.0, 10.0)), 0.0)
    table.current(10.0)
    assert [c.what for c in seen] == ["heard", "gone"]
    fields = seen[0].fields()
    assert fields == {"what": "heard", "id": 101, "position": list(seen[0].outsider.position),
                      "velocity": [4.0, pytest.approx(0.0, abs=1e-12), 0.0], "age": 0.0,
                      "callsign": "OUT101", "emitter_type": 14}


def test_drawn_with_the_peers_latency_compensation() -> None:
    table = OutsiderTable(ORIGIN, SWARM)
    table.offer(report(101, (0.0, 0.0, 10.0), heading=90.0, speed=4.0), 0.0)
    table.offer(report(102, (0.0, 20.0, 10.0), heading=0.0, speed=2.0, tslc=2), 1.0)
    drawn = drawn_outsiders(table.current(1.5), 1.5, horizon=2.0)
    assert drawn.ids == (101,) and drawn.beyond == (102,)  # 102's report is 2.5 s old
    assert drawn.positions[0] == pytest.approx((6.0, 0.0, 10.0), abs=1e-6)  # 4 m/s x 1.5 s
    assert drawn.ages == pytest.approx([1.5])
    everything = drawn_outsiders(table.current(1.5), 1.5)
    assert everything.ids == (101, 102)
    assert everything.positions[1] == pytest.approx((0.0, 25.0, 10.0), abs=1e-6)
    empty = drawn_outsiders((), 0.0)
    assert empty.ids == () and empty.positions.shape == (0, 3)


def test_radius_from_the_mission_else_the_default() -> None:
    assert outsider_radius(101, {101: 2.5}) == 2.5
    assert outsider_radius(7, {101: 2.5}) == DEFAULT_RADIUS


def test_mavsdks_adsb_vehicle_converts() -> None:
    v = SimpleNamespace(icao_address=101, latitude_deg=50.0, longitude_deg=14.0,
                        absolute_altitude_m=310.0, heading_deg=45.0,
                        horizontal_velocity_m_s=3.0, vertical_velocity_m_s=0.5, tslc_s=1,
                        emitter_type=14, callsign="OUT101")
    assert report_of(v) == AdsbReport(101, 50.0, 14.0, 310.0, 45.0, 3.0, 0.5, 1, 14, "OUT101")


def test_the_vehicles_snapshot_carries_the_current_outsiders() -> None:
    from visswarm_fly.agent.autopilot_port import outsider_table
    from visswarm_fly.agent.setpoints import Limits
    from visswarm_fly.agent.telemetry import VehicleSnapshot
    from visswarm_fly.agent.vehicle import Vehicle

    vehicle = Vehicle("udpin://127.0.0.1:1", ORIGIN, Limits(3.0, 5.0), swarm_ids=SWARM)
    assert VehicleSnapshot().outsiders == () and vehicle.snapshot().outsiders == ()
    table = outsider_table(vehicle)
    assert table is vehicle.outsiders and table.swarm_ids == frozenset(SWARM)
    now = time.monotonic()
    table.offer(report(2, (0.0, 0.0, 10.0)), now)  # a peer's id: not an outsider
    table.offer(report(101, (0.0, 0.0, 10.0)), now)
    assert [o.id for o in vehicle.snapshot().outsiders] == [101]
    table.offer(report(102, (0.0, 0.0, 10.0)), now - 10.0)  # received long ago: stale now
    assert [o.id for o in vehicle.snapshot().outsiders] == [101]
    assert outsider_table(SimpleNamespace()) is None  # type: ignore[arg-type]
