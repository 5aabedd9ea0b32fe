"""SIGTERM and Ctrl-C reach a real `mission run` process while its vehicle cannot land (an
agent stand-in on real Zenoh that takes off and never comes down): the station commands
land, writes the run directory and leaves within 5 s; a second Ctrl-C leaves at once.
With no agent on the network it gives up right after --ready-timeout and says where it
looked."""

from __future__ import annotations

import asyncio
import json
import signal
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

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]
SWARM = "intr"
MISSION = {
    "name": "intr",
    "swarm": {"agents": 1, "radius": 0.5, "start": {"positions": [[0.0, 0.0, 5.0]]}},
    "flight": {"takeoff_altitude": 5.0},
}
# The station's own budget is 5 s; a real process on a loaded 2-core machine gets margin
# (without the fix it waits for the landing up to land_timeout, 90 s).
EXIT_BOUND = 12.0


async def _interrupt_in_takeoff(tmp_path: Path, signals: list[int]) -> tuple[int, float, Path]:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION))
    mission = load_mission(path)
    base = free_port_block(2)
    out = tmp_path / "run"
    session = await asyncio.to_thread(open_session, loopback_settings(base, 1, 1))
    standin = StandIn(1, mission, SWARM)
    stop = asyncio.Event()
    serving = asyncio.create_task(run_standins(session, [standin], stop))
    ground = subprocess.Popen(
        [sys.executable, "-m", "visswarm_fly.cli", "mission", "run", str(path), "--out", str(out),
         "--swarm", SWARM, *zenoh_args(base, 0, 1)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        log = out / "ground.log"
        deadline = time.monotonic() + 60.0
        while not (log.exists() and "taking off ..." in log.read_text()):
            assert ground.poll() is None, ground.communicate()
            assert time.monotonic() < deadline, "the station never took off"
            await asyncio.sleep(0.1)
        while standin.state == "idle":
            await asyncio.sleep(0.1)
        await asyncio.sleep(0.5)
        sent = time.monotonic()
        for sig in signals:
            ground.send_signal(sig)
            await asyncio.sleep(0.3)
        _, stderr = await asyncio.to_thread(ground.communicate, timeout=100)
        elapsed = time.monotonic() - sent
        code = ground.returncode
    finally:
        if ground.poll() is None:
            ground.kill()
        stop.set()
        await serving
        await asyncio.to_thread(session.close)
    assert "Traceback" not in stderr, stderr
    assert any(c.kind == "land" for c in standin.commands), "land was never commanded"
    return code, elapsed, out


@pytest.mark.asyncio
async def test_sigterm_lands_writes_the_run_and_leaves_within_seconds(tmp_path: Path) -> None:
    code, elapsed, out = await _interrupt_in_takeoff(tmp_path, [signal.SIGTERM])
    assert elapsed < EXIT_BOUND, elapsed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "aborted" and code == summary["exit_status"] == 3
    assert summary["interrupted"] and not summary["landed"]
    kinds = [(c["kind"], c["sender"]) for c in summary["commands"]]
    assert ("takeoff", "ground") in kinds and ("land", "ground") in kinds
    log = (out / "ground.log").read_text()
    assert "ground-station silence" in log  # says what the agents do if they missed it
    assert (out / "metrics.png").is_file()
    assert_no_traceback(out)


@pytest.mark.asyncio
async def test_a_second_ctrl_c_leaves_at_once(tmp_path: Path) -> None:
    code, elapsed, out = await _interrupt_in_takeoff(tmp_path, [signal.SIGINT, signal.SIGINT])
    assert elapsed < EXIT_BOUND, elapsed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "aborted" and code == 3
    assert "leaving at once" in (out / "ground.log").read_text()
    assert not (out / "metrics.png").exists()  # at once: no plots (`visswarm-fly plot` draws them)
    assert_no_traceback(out)


def test_ready_timeout_with_no_agent_gives_up_at_once_and_says_where_it_looked(
    tmp_path: Path,
) -> None:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION))
    port = free_port_block(2)
    listen, connect = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{port + 1}"
    started = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "mission", "run", str(path),
         "--out", str(tmp_path / "run"), "--ready-timeout", "5", "--swarm", "nobody",
         "--zenoh-listen", listen, "--zenoh-connect", connect, "--insecure"],
        capture_output=True, text=True, timeout=100,
    )
    elapsed = time.monotonic() - started
    # 5 s of waiting plus start-up and the plots on a loaded machine; without the fix it
    # waited land_timeout (90 s) to land agents it never saw.
    assert elapsed < 5.0 + 25.0, elapsed
    assert done.returncode == 1, done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert line.startswith("mission run: failed: no agent was seen within --ready-timeout 5 s")
    assert "swarm 'nobody'" in line and listen in line and connect in line, line
    assert "Traceback" not in done.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["outcome"] == "failed" and summary["exit_status"] == 1
    assert [c["kind"] for c in summary["commands"]] == ["mission"]  # no takeoff, no land
    assert "landing ..." not in (tmp_path / "run" / "ground.log").read_text()
