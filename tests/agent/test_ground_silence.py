"""The ground station falls silent -> the agent holds, then lands (virtual time, the
shipped code: tests/rehearsal/swarm.py)."""

from __future__ import annotations

from pathlib import Path

from tests.agent.harness import swarm_on, take_off, write_mission
from tests.rehearsal.swarm import VirtualSwarm


def test_silent_ground_station_hold_then_land(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1,
                            flight={"ground_hold_after": 2.0, "ground_land_after": 5.0})
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        ground = swarm.ground
        take_off(ground, 1)
        swarm_on(ground, 1)
        silent = ground.silence()  # the last heartbeat went out then
        s = ground.wait_for(1, lambda s: s.state == "hold", 5.0, "hold")
        assert 2.0 <= swarm.world.now - silent < 2.0 + 0.5 + 0.1  # hold_after, a status
        assert "ground station silent" in s.last_error
        s = ground.wait_for(1, lambda s: s.state in ("landing", "idle"), 6.0, "landing")
        assert 5.0 <= swarm.world.now - silent < 5.0 + 0.5 + 0.1
        ground.wait_for(1, lambda s: s.state == "idle" and not s.in_air, 40.0, "landed")
        swarm.run_until(lambda: swarm.model(1).on_ground and not swarm.model(1).armed, 5.0,
                        "down and disarmed")
