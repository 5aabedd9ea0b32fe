"""Integration: a second agent launched with an id already flying is refused (exit 2); an
agent that sees another process with its id while landing keeps landing and leaves only
once landed and disarmed (issue 8, bug 3). Secured, like a real flight (both hold agent-1's
certificate: the liveliness token is its own)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.agent.harness import (
    SWARM,
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    log_events,
    take_off,
    write_mission,
)
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.messages import Pose, encode_pose

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]


def test_second_agent_with_same_id_is_refused(tmp_path: Path, swarm_keys: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 2)
    # waits for its (absent) vehicle
    first = AgentProcess(1, mav, zen, 2, mission, tmp_path, keys_dir=swarm_keys)
    try:
        end = time.monotonic() + 20.0
        while not any('"connecting"' in p.read_text() for p in tmp_path.glob("agent-1-*.jsonl")):
            assert time.monotonic() < end and first.proc.poll() is None, first.stderr()
            time.sleep(0.1)  # its liveliness token is declared before it connects
        log_dir = tmp_path / "second"
        log_dir.mkdir()
        # The second one listens where agent 2 would, so the two meet on loopback.
        second = AgentProcess(1, mav + 1, zen + 1, 2, mission, log_dir, keys_dir=swarm_keys)
        code = second.proc.wait(30.0)
        second.stop()
        assert code == 2
        error = second.stderr().strip().splitlines()[-1]
        assert "agent id 1 is already in use" in error and "--id" in error
        assert first.proc.poll() is None  # the first one is unaffected
    finally:
        first.stop()


def test_agent_refuses_a_vehicle_with_another_system_id(tmp_path: Path) -> None:
    from visswarm_fly.sitl import Fleet

    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 2)
    with Fleet(count=1, base_port=mav):  # system id 1 sends to mav + 0
        agent = AgentProcess(2, mav - 1, zen, 2, mission, tmp_path)  # --id 2 on mav + 0
        try:
            assert agent.proc.wait(40.0) == 2
        finally:
            agent.stop()
        assert "has system id 1, not --id 2" in agent.stderr()


def test_duplicate_id_while_landing_keeps_landing_then_exits_disarmed(tmp_path: Path) -> None:
    from visswarm_fly.sitl import Fleet

    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav) as fleet:
        ground = GroundLink(zen, 1)
        try:
            agent = AgentProcess(1, mav, zen, 1, mission, tmp_path)
            with agents_running([agent]):
                take_off(ground, 1)
                status = ground.command(1, "land")
                assert status.ack is not None and status.ack.accepted
                # Another process puts poses with id 1 while the vehicle lands.
                impostor = Pose(id=1, seq=10**9, stamp=time.time(), lat=50.0764, lon=14.4180,
                                alt=305.0, vel_ned=(0.0, 0.0, 0.0), state="hold")  # fmt: skip
                ground.put_raw(keys.pose_key(SWARM, 1), encode_pose(impostor))
                reason = "another process flies with id 1"
                s = ground.wait_for(1, lambda s: s.reason == reason, 5.0, "duplicate reported")
                assert s.state == "landing" and s.armed
                code = agent.proc.wait(60.0)
                assert code == 2
                assert not fleet.vehicles[0].state.armed  # it left only once disarmed
            landed = log_events(tmp_path, 1, "landed")
            refused = log_events(tmp_path, 1, "refused")
            assert landed and refused and landed[0]["mono"] < refused[0]["mono"]
            assert [e["exit_code"] for e in log_events(tmp_path, 1, "stop")] == [2]
            assert not log_events(tmp_path, 1, "crash")
        finally:
            ground.close()
