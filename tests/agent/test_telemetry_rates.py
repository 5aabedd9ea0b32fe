"""The telemetry the agent asks of the autopilot: the streams it reads at the rates it needs,
the attitude streams it never reads stopped (`agent.vehicle.TELEMETRY_RATES`), and a refused
rate never stops the rest (a fake MAVSDK telemetry plugin, no autopilot)."""

from __future__ import annotations

from typing import Any

from visswarm_fly.agent import telemetry as telemetry_module
from visswarm_fly.agent.setpoints import Limits
from visswarm_fly.agent.telemetry import TELEMETRY_RATES
from visswarm_fly.agent.vehicle import Vehicle
from visswarm_fly.mission.schema import Origin


class FakeTelemetry:
    """Records every `set_rate_*` call; `subscribe_*` accepts and ignores the callback;
    the setters named in `refuse` raise as MAVSDK does when the autopilot denies one."""

    def __init__(self, refuse: frozenset[str] = frozenset()) -> None:
        self.rates: list[tuple[str, float]] = []
        self.subscribed: list[str] = []
        self.refuse = refuse

    def __getattr__(self, name: str) -> Any:
        if name.startswith("set_rate_"):

            def setter(rate: float) -> None:
                self.rates.append((name, rate))
                if name in self.refuse:
                    raise RuntimeError(f"{name}: DENIED")

            return setter
        if name.startswith("subscribe_"):
            return lambda callback: self.subscribed.append(name)
        raise AttributeError(name)


class FakeSystem:
    def subscribe_is_connected(self, callback: Any) -> None:
        pass


def subscribed_vehicle(telemetry: FakeTelemetry) -> Vehicle:
    v = Vehicle("udpin://127.0.0.1:1", Origin(), Limits(2.0, 2.0))
    v.state.subscribe(telemetry, FakeSystem(), None)
    return v


def test_the_agent_asks_the_rates_it_needs_and_stops_the_attitude_streams() -> None:
    telemetry = FakeTelemetry()
    subscribed_vehicle(telemetry)
    asked = dict(telemetry.rates)
    assert asked == dict(TELEMETRY_RATES)
    assert asked["set_rate_position"] == telemetry_module.POSITION_RATE == 30.0
    assert asked["set_rate_position_velocity_ned"] == telemetry_module.LOCAL_RATE == 5.0
    assert asked["set_rate_gps_info"] == telemetry_module.GPS_RATE == 2.0
    assert asked["set_rate_attitude_euler"] < 0  # MAVSDK: a rate < 0 stops the stream
    assert asked["set_rate_attitude_quaternion"] < 0
    # Nothing it stops is read: the attitude streams have no subscriber.
    assert not {"subscribe_attitude_euler", "subscribe_attitude_quaternion"} & set(
        telemetry.subscribed
    )
    assert "subscribe_position" in telemetry.subscribed


def test_a_refused_rate_leaves_the_others_asked() -> None:
    telemetry = FakeTelemetry(refuse=frozenset({"set_rate_attitude_euler", "set_rate_gps_info"}))
    subscribed_vehicle(telemetry)
    assert [name for name, _ in telemetry.rates] == [name for name, _ in TELEMETRY_RATES]
