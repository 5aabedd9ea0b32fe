"""Two agents swarm; bad input is counted; a killed agent is forgotten. (Virtual time, the
shipped code: tests/rehearsal/swarm.py.)"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.agent.harness import SWARM, land, swarm_on, take_off, write_mission
from tests.rehearsal.swarm import VirtualGround, VirtualSwarm
from visswarm_fly.agent.options import AgentOptions
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.messages import Pose, encode_pose
from visswarm_fly.mission.schema import FlightConfig
from visswarm_fly.rehearsal.model_vehicle import PHYSICS_HZ
from visswarm_fly.sitl import FlightMode
from visswarm_fly.sitl.params import ParameterTable

pytestmark = pytest.mark.timeout(120)
PEER_TIMEOUT = FlightConfig.peer_timeout  # the shipped 0.5 s
STATUS_PERIOD = 1.0 / AgentOptions.status_hz  # 0.5 s
TICK = 1.0 / AgentOptions.control_hz
OFFBOARD_LOSS = ParameterTable()["COM_OF_LOSS_T"]  # the stub's shipped 1 s


def inject_bad_messages(ground: VirtualGround, stamp: float) -> None:
    # Agent 3 is in the mission but does not fly; a pose of agent 2's own id from another
    # process would make agent 2 hold (a duplicate id), so the junk goes on pose/3.
    pose3 = keys.pose_key(SWARM, 3)
    far = Pose(id=3, seq=5, stamp=stamp, lat=50.2, lon=14.4180, alt=305.0,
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
    mission = write_mission(tmp_path / "m.yaml", 3, flight={"peer_timeout": PEER_TIMEOUT})
    with VirtualSwarm(mission, 2, tmp_path) as swarm:
        ground = swarm.ground

        def apart() -> float:
            return math.dist(swarm.position_enu(1), swarm.position_enu(2))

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
        closest = apart()
        for _ in range(60):  # 6 s
            swarm.run_for(0.1)
            closest = min(closest, apart())
        before = ground.status(1)
        assert before is not None and before.target == (3.0, 6.0, 6.0)

        inject_bad_messages(ground, swarm.world.clock.time())
        s = ground.wait_for(1, lambda s: {"pose.undecodable", "pose.non_finite", "pose.invalid",
                            "pose.out_of_order", "pose.unknown_id", "cmd.undecodable",
                            "cmd.wrong_version", "cmd.unknown_id"} <= set(s.dropped),
                            STATUS_PERIOD + TICK, "dropped counters")
        assert s.state == "swarm" and s.flight_mode == "OFFBOARD"
        s = ground.wait_for(1, lambda s: set(s.neighbours) == {2},
                            PEER_TIMEOUT + STATUS_PERIOD + TICK, "3 forgotten")
        assert s.target == (3.0, 6.0, 6.0)
        assert ground.status(2).state == "swarm"  # type: ignore[union-attr]
        closest = min(closest, apart())
        assert closest > 2.0, closest  # never collided

        # Agent 2's process dies (SIGKILL): its vehicle's offboard-loss failsafe holds it;
        # agent 1 keeps flying and forgets it within the peer timeout.
        dead = swarm.agents[2]
        swarm.world.kill(dead.loop)
        dead.session.close()
        dead.agent.log.close()
        killed = swarm.world.now
        ground.wait_for(1, lambda s: 2 not in s.neighbours, 3.0, "peer forgotten")
        # the peer timeout (its token goes with its session: at once), the next status, a tick
        assert swarm.world.now - killed <= PEER_TIMEOUT + STATUS_PERIOD + TICK
        swarm.run_until(lambda: swarm.model(2).mode is not FlightMode.OFFBOARD,
                        OFFBOARD_LOSS + 2.0 / PHYSICS_HZ, "offboard-loss failsafe")
        assert swarm.world.now - killed > OFFBOARD_LOSS - 1.0 / 20  # its last re-sent setpoint
        assert swarm.model(2).mode in (FlightMode.POSCTL, FlightMode.LOITER)
        assert swarm.model(2).armed and not swarm.model(2).on_ground
        assert swarm.model(2).events.get("offboard_lost") == 1
        s = ground.status(1)
        assert s is not None and s.state == "swarm" and s.flight_mode == "OFFBOARD"
        assert swarm.model(1).mode is FlightMode.OFFBOARD
        land(ground, 1)
