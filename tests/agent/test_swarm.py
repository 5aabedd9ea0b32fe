"""Integration: two agent processes swarm; bad input is counted; a killed agent is forgotten."""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import pytest

from tests.agent.harness import (
    SWARM,
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    land,
    swarm_on,
    take_off,
    write_mission,
)
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.messages import Pose, encode_pose
from visswarm_fly.sitl import Fleet, FlightMode

pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]


def inject_bad_messages(ground: GroundLink) -> None:
    # Agent 3 is in the mission but does not fly; a pose of agent 2's own id from another
    # process would make agent 2 hold (a duplicate id), so the junk goes on pose/3.
    pose3 = keys.pose_key(SWARM, 3)
    far = Pose(id=3, seq=5, stamp=time.time(), lat=50.2, lon=14.4180, alt=305.0,
               vel_ned=(0.0, 0.0, 0.0), state="landing")  # 14 km away, not drawn
    good = Pose(**{**vars(far), "seq": 1})
    ground.put_raw(pose3, b"\xff not json")  # undecodable
    ground.put_raw(pose3, encode_pose(good).replace(b'"alt":305.0', b'"alt":NaN'))  # non-finite
    ground.put_raw(pose3, encode_pose(good).replace(b'"lat":50.2', b'"lat":"x"'))  # invalid
    ground.put_raw(pose3, encode_pose(far))
    ground.put_raw(pose3, encode_pose(good))  # seq 1 after seq 5: out of order
    ground.put_raw(keys.pose_key(SWARM, 9), encode_pose(Pose(**{**vars(good), "id": 9})))
    ground.put_raw(keys.cmd_key(SWARM, 1), b"{")  # undecodable command
    ground.put_raw(keys.cmd_key(SWARM, 1), b'{"v":99,"kind":"land"}')  # wrong version
    ground.send_on(keys.cmd_key(SWARM, 1), 2, "land")  # agent 2's command, on cmd/1


def test_two_agents_swarm_drop_bad_input_and_survive_a_killed_peer(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 3, flight={"peer_timeout": 0.5})
    with Fleet(count=2, base_port=mav) as fleet:
        ground = GroundLink(zen, 2)
        try:
            agents = [AgentProcess(k, mav, zen, 2, mission, tmp_path) for k in (1, 2)]
            with agents_running(agents):
                for k in (1, 2):
                    take_off(ground, k)
                for k in (1, 2):
                    swarm_on(ground, k)
                for k, other in ((1, 2), (2, 1)):
                    s = ground.wait_for(k, lambda s, o=other: o in s.neighbours, 5.0, "neighbour")
                    assert s.neighbours[other] < 0.4  # poses at 10 Hz: fresh
                # Both fly a target a little away; they stay apart (the visual controller).
                ground.command(1, "target", position=(3.0, 6.0, 6.0))
                ground.command(2, "target", position=(3.0, 6.0, 6.0))
                time.sleep(6.0)
                before = ground.status(1)
                assert before is not None and before.target == (3.0, 6.0, 6.0)

                inject_bad_messages(ground)
                s = ground.wait_for(1, lambda s: {"pose.undecodable", "pose.non_finite",
                                    "pose.invalid", "pose.out_of_order", "pose.unknown_id",
                                    "cmd.undecodable", "cmd.wrong_version", "cmd.unknown_id"}
                                    <= set(s.dropped), 5.0, "dropped counters")
                assert s.state == "swarm" and s.flight_mode == "OFFBOARD"
                s = ground.wait_for(1, lambda s: set(s.neighbours) == {2}, 3.0, "3 forgotten")
                assert s.target == (3.0, 6.0, 6.0)
                assert ground.status(2).state == "swarm"  # type: ignore[union-attr]
                p1, p2 = (v.state.position for v in fleet.vehicles)
                a, b = (p1[1] + 0.0, p1[0], -p1[2]), (p2[1] + 6.0, p2[0], -p2[2])
                assert math.dist(a, b) > 2.0  # never collided

                # Agent 2's process dies: its vehicle's offboard-loss failsafe holds it;
                # agent 1 keeps flying and forgets it within the peer timeout.
                agents[1].signal(signal.SIGKILL)
                killed = time.monotonic()
                ground.wait_for(1, lambda s: 2 not in s.neighbours, 3.0, "peer forgotten")
                assert time.monotonic() - killed < 0.5 + 2.0  # peer timeout, status period, margin
                end = time.monotonic() + 5.0
                while fleet.vehicles[1].state.mode is FlightMode.OFFBOARD:
                    assert time.monotonic() < end, "no offboard-loss failsafe"
                    time.sleep(0.1)
                assert fleet.vehicles[1].state.mode in (FlightMode.POSCTL, FlightMode.LOITER)
                assert not fleet.vehicles[1].state.landed
                s = ground.status(1)
                assert s is not None and s.state == "swarm" and s.flight_mode == "OFFBOARD"
                land(ground, 1)
        finally:
            ground.close()
