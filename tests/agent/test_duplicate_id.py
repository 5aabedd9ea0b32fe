"""A second agent launched with an id already flying is refused (exit 2): real processes,
secured like a real flight (both hold agent-1's certificate: the liveliness token is its
own), since what Zenoh's access control and its liveliness query do is the subject.

An agent wired to an autopilot with another system id is refused (exit 2), and an agent
that sees another process with its id while landing keeps landing and leaves only once
landed and disarmed: virtual time, the shipped code
(tests/rehearsal/swarm.py)."""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.agent.harness import (
    SWARM,
    AgentProcess,
    free_block,
    log_events,
    take_off,
    write_mission,
)
from tests.rehearsal.swarm import VirtualSwarm
from visswarm_fly.errors import InputError
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.exchange import id_in_use
from visswarm_fly.fadar.messages import Pose, encode_pose
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rehearsal.model_vehicle import TELEMETRY_HZ, FleetModel, ModelVehicle

pytestmark = pytest.mark.timeout(120)
TICK = 1 / 30  # s, the control loop's period at its default rate
STATUS = 0.5  # s, the status period (2 Hz)
ID_WAIT = float(inspect.signature(id_in_use).parameters["wait"].default)  # s, token search
WATCH = 0.2  # s, how often the agent looks whether it may leave (`Agent._watch_duplicate`)


@pytest.mark.integration
@pytest.mark.timeout(60)
def test_second_agent_with_same_id_is_refused(
    tmp_path: Path, node_keys: Callable[[str], Path]
) -> None:
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 2)
    # waits for its (absent) vehicle
    own = node_keys("agent-1")  # agent 1's own key directory, for both
    first = AgentProcess(1, mav, zen, 2, mission, tmp_path, keys_dir=own)
    try:
        end = time.monotonic() + 20.0
        while not any('"connecting"' in p.read_text() for p in tmp_path.glob("agent-1-*.jsonl")):
            assert time.monotonic() < end and first.proc.poll() is None, first.stderr()
            time.sleep(0.1)  # its liveliness token is declared before it connects
        log_dir = tmp_path / "second"
        log_dir.mkdir()
        # The second one listens where agent 2 would, so the two meet on loopback.
        second = AgentProcess(1, mav + 1, zen + 1, 2, mission, log_dir, keys_dir=own)
        code = second.proc.wait(30.0)
        second.stop()
        assert code == 2
        error = second.stderr().strip().splitlines()[-1]
        assert "agent id 1 is already in use" in error and "--id" in error
        assert first.proc.poll() is None  # the first one is unaffected
    finally:
        first.stop()


def test_agent_refuses_a_vehicle_with_another_system_id(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 2)
    with VirtualSwarm(mission, 1, tmp_path, agents=(2,)) as swarm:  # only vehicle 1 exists
        fleet = swarm.fleet

        def vehicle_1(sysid: int, mission: Mission) -> ModelVehicle:
            return FleetModel.vehicle(fleet, 1, mission)  # --id 2 wired to system id 1

        fleet.vehicle = vehicle_1  # type: ignore[method-assign]
        agent = swarm.agents[2]
        # Refused on connecting: after the id's token search, before any health wait.
        swarm.run_until(agent.task.done, ID_WAIT + 0.1 + TICK,  # + its 0.1 s poll step
                        "the agent ends")
        error = agent.task.exception()
        assert isinstance(error, InputError), error
        assert "has system id 1, not --id 2" in str(error) and str(error).startswith("--connect")
        assert agent.agent.exit_code == 2  # the CLI's exit status for an InputError
        assert not swarm.model(1).armed
    assert [e["exit_code"] for e in log_events(tmp_path, 2, "stop")] == [2]
    assert not log_events(tmp_path, 2, "healthy")


def test_duplicate_id_while_landing_keeps_landing_then_exits_disarmed(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1)
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        ground, model, world = swarm.ground, swarm.model(1), swarm.world
        agent = swarm.agents[1]
        take_off(ground, 1)
        status = ground.command(1, "land")
        assert status.ack is not None and status.ack.accepted
        # Another process puts poses with id 1 while the vehicle lands.
        impostor = Pose(id=1, seq=10**9, stamp=world.clock.time(), lat=50.0764, lon=14.4180,
                        alt=305.0, vel_ned=(0.0, 0.0, 0.0), state="hold")
        ground.put_raw(keys.pose_key(SWARM, 1), encode_pose(impostor))
        put = world.now
        reason = "another process flies with id 1"
        s = ground.wait_for(1, lambda s: s.reason == reason, STATUS + TICK, "duplicate reported")
        assert s.state == "landing" and s.armed and world.now - put <= STATUS + TICK
        assert not model.on_ground
        # It keeps landing: it leaves only once down and disarmed (COM_DISARM_LAND after
        # touch-down), at its next look, once the telemetry says so.
        swarm.run_until(lambda: not model.armed or agent.task.done(), 60.0, "disarmed")
        assert not agent.task.done() and model.on_ground
        disarmed = world.now
        swarm.run_until(agent.task.done, WATCH + 1 / TELEMETRY_HZ + TICK, "the agent leaves")
        assert agent.exit_code == 2
        assert world.now - disarmed > 0.0 and not model.armed  # it left only once disarmed
    landed = log_events(tmp_path, 1, "landed")
    refused = log_events(tmp_path, 1, "refused")
    assert landed and refused and landed[0]["mono"] < refused[0]["mono"]
    assert refused[0]["mono"] >= disarmed
    assert [e["exit_code"] for e in log_events(tmp_path, 1, "stop")] == [2]
    assert not log_events(tmp_path, 1, "crash")
