"""Integration: a second agent launched with an id already flying is refused (exit 2);
secured, like a real flight (both hold agent-1's certificate: the liveliness token is its own)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.agent.harness import AgentProcess, free_block, write_mission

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
