"""The mission station against agent stand-ins made of the real FADAR parts on real Zenoh:
it refuses to take off while agents disagree on the settings, and Ctrl-C lands or holds."""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path
from typing import Any

import pytest

from tests.ports import free_port_block
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.exchange import StatusPublisher
from visswarm_fly.fadar.message_decoding import decode_command
from visswarm_fly.fadar.messages import Status
from visswarm_fly.fadar.session import loopback_settings, open_session
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.station import MissionStation, StationOptions
from visswarm_fly.mission.loader import parse_mission

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]
TOKENS: list[Any] = []
SWARM = "st"
MISSION = parse_mission(
    {"name": "st", "swarm": {"agents": 2, "radius": 0.5,
                             "start": {"positions": [[0, 0, 10], [6, 0, 10]]}}},
    "st.yaml",
)


async def _agents_and_station(
    base: int, tmp_path: Path, hashes: dict[int, str]
) -> tuple[Any, Any, MissionStation, list[str], list[tuple[str, str]]]:
    ground_s, agents_s = await asyncio.gather(
        asyncio.to_thread(open_session, loopback_settings(base, 0, 1)),
        asyncio.to_thread(open_session, loopback_settings(base, 1, 1)),
    )
    try:
        return await _declare(ground_s, agents_s, tmp_path, hashes)
    except BaseException:
        ground_s.close()  # an open session with subscribers hangs the interpreter at exit
        agents_s.close()
        raise


async def _declare(
    ground_s: Any, agents_s: Any, tmp_path: Path, hashes: dict[int, str]
) -> tuple[Any, Any, MissionStation, list[str], list[tuple[str, str]]]:
    commands: list[tuple[str, str]] = []
    agents_s.declare_subscriber(
        f"visswarm/{SWARM}/cmd/*",
        lambda s: commands.append((str(s.key_expr), decode_command(s.payload.to_bytes()).kind)),
    )
    # Keep the tokens: a dropped LivelinessToken is undeclared.
    TOKENS[:] = [agents_s.liveliness().declare_token(keys.alive_key(SWARM, i)) for i in hashes]
    link = GroundLink(ground_s, SWARM, MISSION, asyncio.get_running_loop())
    link.start()
    said: list[str] = []
    options = StationOptions(out_dir=tmp_path / "run", ready_timeout=2.0, land_timeout=3.0)
    station = MissionStation(MISSION, "name: st\n", link, options, said.append)
    return ground_s, agents_s, station, said, commands


async def _publish_status(agents_s: Any, hashes: dict[int, str], stop: asyncio.Event) -> None:
    publishers = {i: StatusPublisher(agents_s, SWARM, i) for i in hashes}
    seq = 0
    while not stop.is_set():
        for agent_id, pub in publishers.items():
            pub.publish(Status(id=agent_id, seq=seq, stamp=time.time(), state="idle",
                               settings_hash=hashes[agent_id]))
        seq += 1
        await asyncio.sleep(0.2)


@pytest.mark.asyncio
async def test_agents_that_disagree_are_never_taken_off(tmp_path: Path) -> None:
    hashes = {1: MISSION.settings_hash(1), 2: "0123456789ab"}
    base = free_port_block(2)
    ground_s, agents_s, station, said, commands = await _agents_and_station(base, tmp_path, hashes)
    stop = asyncio.Event()
    publisher = asyncio.create_task(_publish_status(agents_s, hashes, stop))
    try:
        deadline = time.monotonic() + 10.0
        while station.link.alive != {1, 2} and time.monotonic() < deadline:
            await asyncio.sleep(0.05)  # the two sessions find each other (connect retry)
        code = await station.run()
    finally:
        stop.set()
        await publisher
        station.link.close()
        ground_s.close()
        agents_s.close()
    assert code == 1
    assert any("agent 2: settings 0123456789ab != mission" in line for line in said), said
    kinds = {kind for _, kind in commands}
    assert "takeoff" not in kinds and "swarm" not in kinds
    assert "heartbeat" in kinds  # the keep-alive ran all along
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["outcome"] == "failed" and summary["landed"]


@pytest.mark.asyncio
async def test_ctrl_c_asks_then_holds_and_a_second_one_lands(tmp_path: Path) -> None:
    base = free_port_block(2)
    ground_s, agents_s, station, said, commands = await _agents_and_station(base, tmp_path, {})
    try:
        await asyncio.sleep(0.5)
        station.took_off = True  # as in flight: there is somebody to land
        asked: list[bool] = []
        station.interrupt(lambda: asked.append(True))
        assert asked == [True] and station.paused and not station.landing
        station.answer("h")
        await asyncio.sleep(0.5)
        assert (keys.cmd_key(SWARM, "all"), "hold") in commands
        station.interrupt(lambda: asked.append(True))  # the second Ctrl-C does not ask
        await asyncio.sleep(0.5)
        assert asked == [True] and station.landing and station.interrupted
        assert (keys.cmd_key(SWARM, "all"), "land") in commands
        # Off a terminal there is nobody to ask: the first Ctrl-C lands.
        station2 = MissionStation(MISSION, "", station.link, station.options, said.append)
        station2.interrupt(None)
        assert station2.landing
    finally:
        station.link.close()
        ground_s.close()
        agents_s.close()


@pytest.mark.asyncio
async def test_poses_arriving_after_the_run_directory_closed_reach_no_writer(
    tmp_path: Path,
) -> None:
    """Poses keep coming while the station closes its run directory: no callback may
    write to the closed files (`ValueError: write to closed file` tracebacks)."""
    from visswarm_fly.fadar.messages import Pose, encode_pose
    from visswarm_fly.rundir.writer import RunWriter

    base = free_port_block(2)
    ground_s, agents_s, station, _, _ = await _agents_and_station(base, tmp_path, {})
    loop = asyncio.get_running_loop()
    errors: list[dict[str, Any]] = []
    loop.set_exception_handler(lambda _loop, context: errors.append(context))
    publisher = agents_s.declare_publisher(keys.pose_key(SWARM, 1))
    o = MISSION.origin

    async def poses(stop: asyncio.Event) -> None:
        seq = 0
        while not stop.is_set():
            seq += 1
            pose = Pose(id=1, seq=seq, stamp=time.time(), lat=o.lat, lon=o.lon, alt=o.alt + 10,
                        vel_ned=(0.0, 0.0, 0.0))
            publisher.put(encode_pose(pose))

            await asyncio.sleep(0.01)

    stop = asyncio.Event()
    putting = asyncio.create_task(poses(stop))
    try:
        deadline = time.monotonic() + 10.0
        while station.link.poses.latest(1) is None:  # the sessions find each other
            assert time.monotonic() < deadline
            await asyncio.sleep(0.05)
        station.t0 = time.monotonic()  # as after swarm on: poses are recorded
        station.writer = RunWriter(tmp_path / "run", MISSION.name, MISSION.agent_ids)
        recorded = station.link.poses.accepted
        while station.link.poses.accepted < recorded + 5:  # (the first row compiles the writer)
            assert time.monotonic() < deadline + 30.0
            await asyncio.sleep(0.05)
        await station._finish()  # nobody took off: closes the run directory at once
        await asyncio.sleep(1.0)  # poses still arrive
    finally:
        stop.set()
        await putting
        loop.set_exception_handler(None)
        station.link.close()
        ground_s.close()
        agents_s.close()
    assert errors == []
    rows = (tmp_path / "run" / "trajectory.csv").read_text().splitlines()
    assert len(rows) > 2  # poses were recorded while the run was open
