"""The agent's vehicle port hears the stub's scripted traffic through MAVSDK 4's Transponder
plugin: the outsider in the mission's ENU, a swarm id never taken, a stale one gone."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Iterator

import pytest

from tests.sitl.helpers import free_base_port
from visswarm_fly.agent.outsiders import STALE_AFTER, OutsiderChange
from visswarm_fly.agent.setpoints import Limits
from visswarm_fly.agent.vehicle import Vehicle
from visswarm_fly.core.obstacles import Traffic
from visswarm_fly.mission.schema import Origin
from visswarm_fly.sitl import Fleet
from visswarm_fly.sitl.traffic import TrafficScript

pytestmark = [pytest.mark.integration, pytest.mark.timeout(90)]

PASSING = Traffic(101, 1.0, ((0.0, -10.0, 20.0, 15.0), (8.0, 10.0, 20.0, 15.0)))  # 2.5 m/s east
STILL = Traffic(202, 1.0, ((0.0, 30.0, -5.0, 40.0),))
GHOST = Traffic(2, 1.0, ((0.0, 0.0, 0.0, 10.0),))  # a swarm agent's id: never an outsider


@pytest.fixture
def fleet() -> Iterator[Fleet]:
    script = TrafficScript((PASSING, STILL, GHOST), start=1e5)  # started by the test
    with Fleet(count=2, base_port=free_base_port(2), traffic=script) as running:
        yield running


async def _until(condition, timeout: float) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        await asyncio.sleep(0.05)
    return False


def test_the_vehicle_hears_outsiders_and_drops_them_when_stale(fleet: Fleet) -> None:
    async def fly() -> None:
        vehicle = Vehicle(f"udpin://127.0.0.1:{fleet.config.base_port}", Origin(),
                          Limits(3.0, 5.0), swarm_ids=(1, 2))
        changes: list[OutsiderChange] = []
        vehicle.outsiders.on_change = changes.append
        try:
            await vehicle.connect(20.0)
            assert vehicle.transponder is not None
            assert vehicle.snapshot().outsiders == ()
            fleet.start_traffic()  # traffic time 0: now (the connection took what it took)
            assert await _until(lambda: len(vehicle.snapshot().outsiders) == 2, 20.0)
            traffic = fleet.traffic
            assert traffic is not None
            now = time.monotonic()
            for o in vehicle.snapshot().outsiders:
                script = PASSING if o.id == 101 else STILL
                # where the script had it when the report was sent (within 0.5 s of a report)
                expected = script.position(traffic.time_at(o.received))
                assert expected is not None
                tolerance = 2.5 * (now - o.received) + 1.5 if o.id == 101 else 0.05
                # + the stub's spherical geodesy against the agent's WGS-84 (east: 0.3 % at
                # 50 deg N), the same for every peer's position: the picture stays consistent
                tolerance += 0.005 * max(abs(x) for x in expected)
                assert o.position == pytest.approx(expected, abs=tolerance)
            passing = next(o for o in vehicle.snapshot().outsiders if o.id == 101)
            assert passing.velocity == pytest.approx((2.5, 0.0, 0.0), abs=0.02)
            assert vehicle.outsiders.ignored_swarm > 0  # id 2 reported, never taken
            # the passing one's path ends at traffic time 8 s: gone STALE_AFTER s later, while
            # the still one stays (a CPU stall of more than STALE_AFTER s of this low-priority
            # test may drop it too for a moment: it then comes back as heard)
            def passed() -> bool:
                return any(c.what == "gone" and c.outsider.id == 101 for c in changes)

            assert await _until(passed, 8.0 + STALE_AFTER + 20.0)
            assert await _until(lambda: [o.id for o in vehicle.snapshot().outsiders] == [202], 10.0)
            seen = [(c.what, c.outsider.id) for c in changes]
            assert seen[:2] in ([("heard", 101), ("heard", 202)], [("heard", 202), ("heard", 101)])
            assert all(c.outsider.id != 2 for c in changes)
        finally:
            vehicle.close()

    asyncio.run(fly())
