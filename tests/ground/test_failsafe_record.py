"""A real `mission run` process flies agent stand-ins (real Zenoh) through every phase; two
of them go into failsafe during the mission: the station notices (ground.log, the record),
`mission resume 1` from another terminal takes agent 1 back (in the record with its
answer), agent 2 is never resumed: outcome `failsafe`, exit status 5."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tests.ground.flight_logs import assert_no_traceback
from tests.ground.standin import StandIn, run_standins
from tests.ports import free_port_block
from visswarm_fly.fadar.session import loopback_settings, open_session
from visswarm_fly.launch.ports import zenoh_args
from visswarm_fly.mission.loader import load_mission

pytestmark = [pytest.mark.integration, pytest.mark.timeout(150)]
SWARM = "fsr"
MISSION = {
    "name": "fsr",
    "swarm": {"agents": 2, "radius": 0.5,
              "start": {"positions": [[0.0, 0.0, 5.0], [6.0, 0.0, 5.0]]}},
    "flight": {"takeoff_altitude": 5.0},
    "sim": {"duration": 12.0},
    "steps": [{"at": 12.0, "land": {"agents": "all"}}],
}


async def _wait_for(predicate, what: str, seconds: float = 60.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + seconds
    while not predicate():
        assert time.monotonic() < deadline, what
        await asyncio.sleep(0.1)


@pytest.mark.asyncio
async def test_failsafes_and_a_resume_are_in_the_record(tmp_path: Path) -> None:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION))
    mission = load_mission(path)
    base = free_port_block(3)
    out = tmp_path / "run"
    session = await asyncio.to_thread(open_session, loopback_settings(base, 1, 2))
    standins = [StandIn(k, mission, SWARM, after_takeoff="hold", flies=True) for k in (1, 2)]
    stop = asyncio.Event()
    serving = asyncio.create_task(run_standins(session, standins, stop))
    ground = subprocess.Popen(
        [sys.executable, "-m", "visswarm_fly.cli", "mission", "run", str(path), "--out", str(out),
         "--swarm", SWARM, *zenoh_args(base, 0, 2)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    log = out / "ground.log"
    try:
        await _wait_for(lambda: all(s.state == "swarm" for s in standins), "swarm never on")
        await _wait_for(lambda: "switching the swarm on: done" in log.read_text(), "no swarm on")
        for s in standins:
            s.state, s.last_error = "failsafe", "offboard lost: the autopilot holds"
        await _wait_for(lambda: log.read_text().count("in failsafe") == 2, "failsafe unnoticed")
        resume = await asyncio.to_thread(
            subprocess.run,
            [sys.executable, "-m", "visswarm_fly.cli", "mission", "resume", "1", "--swarm", SWARM,
             "--wait", "3", "--zenoh-connect", f"tcp/127.0.0.1:{base + 1}", "--insecure"],
            capture_output=True, text=True, timeout=60,
        )
        assert resume.returncode == 0, resume.stdout + resume.stderr
        assert resume.stdout.strip() == "agent 1: resume accepted"
        standins[1].state = "hold"  # 2 stays out of the swarm until the mission lands it
        _, stderr = await asyncio.to_thread(ground.communicate, timeout=100)
    finally:
        if ground.poll() is None:
            ground.kill()
        stop.set()
        await serving
        await asyncio.to_thread(session.close)
    assert ground.returncode == 5, stderr
    assert "mission run: failsafe" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "failsafe" and summary["exit_status"] == 5
    assert summary["landed"]
    record = summary["commands"]
    failsafes = [c for c in record if c["kind"] == "failsafe"]
    assert sorted((c["sender"], c["target"], c["reason"]) for c in failsafes) == [
        (f"agent-{k}", k, "offboard lost: the autopilot holds") for k in (1, 2)
    ], failsafes
    assert all(c["t"] is not None and c["t"] >= 0.0 for c in failsafes)
    resumes = [c for c in record if c["kind"] == "resume"]
    assert len(resumes) == 1 and resumes[0]["sender"] == "cli" and resumes[0]["target"] == 1
    assert resumes[0]["acks"] == {"1": {"accepted": True, "reason": ""}}
    text = log.read_text()
    assert "`visswarm-fly mission resume 2` takes it back" in text
    assert "agent 1: resume from cli accepted" in text
    assert_no_traceback(out)
