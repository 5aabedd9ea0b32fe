"""Integration: an agent started without --mission says so (status `idle`, "no mission", at
2 Hz) and takes the mission the ground hands out (secured: the hand-out is signed with the
ground key, the agent runs with --keys)."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    log_events,
    write_mission,
)
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.sitl import Fleet

pytestmark = [pytest.mark.integration, pytest.mark.timeout(90)]


def test_agent_takes_the_handed_out_mission(tmp_path: Path, swarm_keys: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    path = write_mission(tmp_path / "m.yaml", 1, observation={"noise_std": 0.01})
    expected = load_mission(path).settings_hash(1)
    with Fleet(count=1, base_port=mav):
        ground = GroundLink(zen, 1, keys_dir=swarm_keys)
        stop = threading.Event()

        def hand_out() -> None:  # re-sent at 1 Hz, as the ground station does
            while not stop.wait(1.0):
                ground.hand_out(path.read_text())

        sender = threading.Thread(target=hand_out, daemon=True)
        try:
            agent = AgentProcess(1, mav, zen, 1, None, tmp_path, keys_dir=swarm_keys)
            with agents_running([agent]):
                # Before the hand-out: idle, "no mission", at 2 Hz (issue 15).
                s = ground.wait_for(1, lambda s: s.reason == "no mission", 40.0, "no mission")
                assert s.state == "idle" and s.last_error == "no mission" and not s.settings_hash
                first = s
                s = ground.wait_for(1, lambda s: s.seq >= first.seq + 4, 10.0, "2 Hz status")
                assert s.stamp - first.stamp < 4 * 0.5 + 3.0  # 2 Hz, a generous margin
                status = ground.command(1, "takeoff", altitude=5.0)
                assert status.ack is not None and not status.ack.accepted
                assert status.ack.reason == "no mission" and status.state == "idle"

                sender.start()
                s = ground.wait_for(1, lambda s: s.state == "idle" and s.settings_hash == expected,
                                    40.0, "idle with a mission")  # fmt: skip
                assert s.reason == "" and s.last_error == ""
                assert list(tmp_path.glob("mission-*.yaml"))  # kept next to the run log
                # The run log says the agent runs secured (TLS, access control, signatures).
                assert [e["secured"] for e in log_events(tmp_path, 1, "start")] == [True]
                status = ground.command(1, "hold")  # still a working agent
                assert status.ack is not None and not status.ack.accepted
        finally:
            stop.set()
            if sender.is_alive():
                sender.join(2.0)
            ground.close()
