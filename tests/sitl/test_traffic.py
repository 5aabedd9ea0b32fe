"""Scripted traffic: the stub reports outsiders as ADSB_VEHICLE.

The fleet runs in lockstep on a clock of the test's own (`Fleet.serve`); what the vehicles
send is read from real UDP sockets where the agents would listen and parsed by pymavlink.
"""

from __future__ import annotations

import itertools
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.sitl.helpers import free_base_port
from visswarm_fly.core.obstacles import Traffic
from visswarm_fly.errors import InputError
from visswarm_fly.sitl import Fleet, geodetic_to_ned
from visswarm_fly.sitl.fleet_config import DEFAULT_ORIGIN, FleetConfig, parse_fleet
from visswarm_fly.sitl.geodesy import GeoPoint
from visswarm_fly.sitl.traffic import (
    ADSB_FLAGS,
    ADSB_RATE_HZ,
    TrafficClock,
    TrafficScript,
    adsb_report,
    script_of,
    velocity_at,
)

DT = 0.01  # s, the fleet's physics tick
# East along y = 10 at 15 m, 4 m/s, from t = 2 s to t = 12 s; then a climb for 5 s.
CROSSING = Traffic(101, 1.0, ((2.0, -20.0, 10.0, 15.0), (12.0, 20.0, 10.0, 15.0),
                              (17.0, 20.0, 10.0, 20.0)))
STILL = Traffic(202, 2.0, ((0.0, 5.0, -5.0, 30.0),))


def _decode(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    """The message as a receiver sees it: packed, then parsed by pymavlink."""
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    parsed = mavlink.MAVLink(None).parse_buffer(msg.pack(sender))
    assert parsed is not None and len(parsed) == 1
    return parsed[0]


def test_a_report_carries_the_outsider_where_and_how_fast_it_is() -> None:
    origin = GeoPoint(50.0764, 14.4180, 300.0)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    msg = _decode(adsb_report(mav, CROSSING, 7.0, origin))  # halfway: x = 0
    assert msg.get_type() == "ADSB_VEHICLE" and msg.ICAO_address == 101
    north, east, down = geodetic_to_ned(origin, GeoPoint(msg.lat * 1e-7, msg.lon * 1e-7,
                                                         msg.altitude * 1e-3))
    assert (east, north, -down) == pytest.approx((0.0, 10.0, 15.0), abs=0.02)  # degE7: ~1 cm
    assert msg.altitude == 315_000 and msg.altitude_type == mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC
    assert msg.heading == 9000  # course over ground: east, cdeg clockwise from north
    assert (msg.hor_velocity, msg.ver_velocity) == (400, 0)  # cm/s
    assert msg.flags == ADSB_FLAGS
    assert msg.flags & mavlink.ADSB_FLAGS_VALID_COORDS and msg.flags & mavlink.ADSB_FLAGS_SIMULATED
    assert msg.emitter_type == mavlink.ADSB_EMITTER_TYPE_UAV and msg.tslc == 0
    assert msg.callsign == "OUT101"
    climbing = _decode(adsb_report(mav, CROSSING, 14.0, origin))
    assert (climbing.hor_velocity, climbing.ver_velocity) == (0, 100)
    assert climbing.altitude == 317_000


def test_an_outsider_is_reported_only_while_it_is_in_the_world() -> None:
    mav = mavlink.MAVLink(None)
    assert adsb_report(mav, CROSSING, 1.99, DEFAULT_ORIGIN) is None
    assert adsb_report(mav, CROSSING, 2.0, DEFAULT_ORIGIN) is not None
    assert adsb_report(mav, CROSSING, 17.0, DEFAULT_ORIGIN) is not None
    assert adsb_report(mav, CROSSING, 17.01, DEFAULT_ORIGIN) is None
    assert adsb_report(mav, STILL, -0.1, DEFAULT_ORIGIN) is None
    assert adsb_report(mav, STILL, 1e4, DEFAULT_ORIGIN) is not None  # still from t = 0 on
    assert velocity_at(STILL, 5.0) == (0.0, 0.0, 0.0)
    assert velocity_at(CROSSING, 0.0) == (4.0, 0.0, 0.0)


def test_heading_is_clockwise_from_north() -> None:
    mav = mavlink.MAVLink(None)
    for (dx, dy), heading in (((0.0, 1.0), 0), ((1.0, 0.0), 9000), ((0.0, -1.0), 18000),
                              ((-1.0, 0.0), 27000), ((-1.0, 1.0), 31500)):
        o = Traffic(300, 1.0, ((0.0, 0.0, 0.0, 10.0), (10.0, 10 * dx, 10 * dy, 10.0)))
        assert _decode(adsb_report(mav, o, 5.0, DEFAULT_ORIGIN)).heading == heading


class Listener:
    """The agents' side: a UDP socket on each vehicle's destination port."""

    def __init__(self, fleet: Fleet) -> None:
        self.socks = []
        for index in range(fleet.config.count):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(fleet.config.destination(index))
            sock.setblocking(False)
            self.socks.append(sock)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.reports: list[list[tuple[float, mavlink.MAVLink_message]]] = [[] for _ in self.socks]

    def drain(self, now: float) -> None:
        for index, sock in enumerate(self.socks):
            while True:
                try:
                    data = sock.recv(65535)
                except BlockingIOError:
                    break
                for msg in self.parser.parse_buffer(data) or []:
                    if msg.get_type() == "ADSB_VEHICLE":
                        assert msg.get_srcSystem() == index + 1
                        self.reports[index].append((now, msg))

    def close(self) -> None:
        for sock in self.socks:
            sock.close()


@pytest.fixture
def traffic_fleet() -> Iterator[tuple[Fleet, Listener]]:
    script = TrafficScript((CROSSING, STILL))
    fleet = Fleet(count=2, base_port=free_base_port(2), traffic=script)
    listener = Listener(fleet)  # bound before the vehicles send
    fleet.bind()
    try:
        yield fleet, listener
    finally:
        fleet.stop()
        listener.close()


def _fly(fleet: Fleet, listener: Listener, seconds: float) -> float:
    """Serve the fleet for `seconds` of its own clock from its boot; traffic time 0 = boot.
    Returns the boot time (s, the fleet's clock)."""
    boot = fleet.vehicles[0].boot_time
    fleet.start_traffic(boot)
    for tick in range(round(seconds / DT) + 1):
        now = boot + tick * DT
        fleet.serve(now)
        listener.drain(now - boot)
    return boot


def test_every_vehicle_reports_every_present_outsider_at_the_rate(
    traffic_fleet: tuple[Fleet, Listener],
) -> None:
    fleet, listener = traffic_fleet
    _fly(fleet, listener, 20.0)
    for reports in listener.reports:
        still = [t for t, m in reports if m.ICAO_address == 202]
        crossing = [t for t, m in reports if m.ICAO_address == 101]
        # 2 Hz each: 20 s of the still one (t = 0 on), 15 s of the crossing one (2 to 17 s)
        assert abs(len(still) - 20.0 * ADSB_RATE_HZ) <= 1
        assert abs(len(crossing) - 15.0 * ADSB_RATE_HZ) <= 1
        assert min(crossing) >= 2.0 and max(crossing) <= 17.0
        gaps = [b - a for a, b in itertools.pairwise(still)]
        assert max(gaps) == pytest.approx(1.0 / ADSB_RATE_HZ, abs=DT + 1e-9)
    assert all(v.stats["adsb_reports"] > 0 for v in fleet.vehicles)


def test_the_reports_follow_the_path_on_the_traffic_clock(
    traffic_fleet: tuple[Fleet, Listener],
) -> None:
    fleet, listener = traffic_fleet
    _fly(fleet, listener, 13.0)
    origin = fleet.config.origin
    for t, msg in listener.reports[1]:
        if msg.ICAO_address != 101:
            continue
        north, east, down = geodetic_to_ned(origin, GeoPoint(msg.lat * 1e-7, msg.lon * 1e-7,
                                                             msg.altitude * 1e-3))
        expected = CROSSING.position(t)
        assert expected is not None
        assert (east, north, -down) == pytest.approx(expected, abs=0.03)


def test_set_message_interval_changes_the_traffic_rate(
    traffic_fleet: tuple[Fleet, Listener],
) -> None:
    fleet, listener = traffic_fleet
    vehicle = fleet.vehicles[0]
    params = (float(mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE), 1e6, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert vehicle.commands.set_interval(params) == mavlink.MAV_RESULT_ACCEPTED
    _fly(fleet, listener, 10.0)
    still = [t for t, m in listener.reports[0] if m.ICAO_address == 202]
    assert abs(len(still) - 10) <= 1  # 1 Hz now on vehicle 1
    assert abs(len([m for _, m in listener.reports[1] if m.ICAO_address == 202]) - 20) <= 1
    reset = (float(mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert vehicle.commands.set_interval(reset) == mavlink.MAV_RESULT_ACCEPTED
    assert vehicle.intervals[mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE] == 1.0 / ADSB_RATE_HZ


def test_a_fleet_without_traffic_sends_no_adsb_and_refuses_its_interval() -> None:
    fleet = Fleet(count=1, base_port=free_base_port(1))
    fleet.bind()
    try:
        vehicle = fleet.vehicles[0]
        assert mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE not in vehicle.intervals
        assert not vehicle.send_traffic()
    finally:
        fleet.stop()


# -- the fleet file and the command line ------------------------------------------------


def test_the_fleet_file_takes_the_missions_traffic_schema() -> None:
    data = {"count": 3, "traffic_start": 5.0, "traffic_rate": 1.0,
            "traffic": [{"id": 101, "radius": 1.5, "path": [[0, 0, 0, 10], [10, 50, 0, 10]]}]}
    config = parse_fleet(data, Path("fleet.yaml"))
    assert config.traffic == TrafficScript(
        (Traffic(101, 1.5, ((0.0, 0.0, 0.0, 10.0), (10.0, 50.0, 0.0, 10.0))),), None, 5.0, 1.0
    )
    assert parse_fleet({"count": 3}, Path("fleet.yaml")).traffic is None


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"count": 3, "traffic": [{"id": 2, "radius": 1, "path": [[0, 0, 0, 1]]}]},
         "fleet.yaml: traffic[0].id: must not be a swarm agent's id (1 to 3), got 2"),
        ({"traffic": [{"id": 2_000_000, "radius": 1, "path": [[0, 0, 0, 1]]}]},
         "fleet.yaml: traffic[0].id: must be <= 1000000"),
        ({"traffic": [{"id": 9, "radius": 1, "path": [[1, 0, 0, 1], [1, 0, 0, 1]]}]},
         "fleet.yaml: traffic[0].path[1]: times must rise strictly"),
        ({"traffic_rate": 50.0, "traffic": []}, "fleet.yaml: traffic_rate: "),
        ({"traffic_start": -1.0}, "fleet.yaml: traffic_start: "),
    ],
)
def test_a_bad_traffic_key_is_one_line(data: dict[str, object], message: str) -> None:
    with pytest.raises(InputError) as error:
        parse_fleet(data, Path("fleet.yaml"))
    assert str(error.value).startswith(message)


def test_an_outsider_id_must_be_an_icao_address() -> None:
    with pytest.raises(InputError, match=r"^x: traffic\[1\]\.id: must be at most 16777215"):
        script_of((STILL, Traffic(0x1000000, 1.0, ((0.0, 0.0, 0.0, 1.0),))), "x")


def test_the_mission_gives_its_traffic_about_its_origin(tmp_path: Path) -> None:
    from visswarm_fly.sitl.command import _with_traffic

    mission = tmp_path / "m.yaml"
    mission.write_text(
        "name: t\norigin: {lat: 47.0, lon: 8.0, alt: 500.0}\n"
        "swarm: {agents: 2, start: {positions: [[0, 0, 5], [5, 0, 5]]}}\n"
        "world:\n  traffic:\n    - {id: 7, radius: 1.0, path: [[0, 0, 0, 20], [9, 9, 0, 20]]}\n"
    )
    config = _with_traffic(FleetConfig(count=2), mission, "3")
    assert config.traffic is not None
    assert [o.id for o in config.traffic.traffic] == [7]
    assert config.traffic.origin == GeoPoint(47.0, 8.0, 500.0) and config.traffic.start == 3.0
    with pytest.raises(InputError, match="outsider id 7 is a vehicle's system id"):
        _with_traffic(FleetConfig(count=10), mission, None)
    assert _with_traffic(FleetConfig(), None, "2.5").traffic == TrafficScript(start=2.5)
    assert _with_traffic(FleetConfig(count=2), mission, "signal").traffic.start is None  # type: ignore[union-attr]
    bad = r"^--traffic-start: must be 0 to 1e6 s or `signal`, got 'soon'$"
    with pytest.raises(InputError, match=bad):
        _with_traffic(FleetConfig(count=2), mission, "soon")


def test_traffic_waits_for_its_start_when_told_to() -> None:
    clock = TrafficClock(TrafficScript((STILL,), start=None), GeoPoint(47.0, 8.0, 500.0), None)
    mav = mavlink.MAVLink(None, srcSystem=1)
    assert clock.time_at(100.0) is None and clock.reports(mav, 100.0) == []
    clock.epoch = 100.0
    assert clock.time_at(101.5) == 1.5 and len(clock.reports(mav, 101.5)) == 1
