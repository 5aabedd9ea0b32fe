"""One-shot ground commands as real processes on real Zenoh (loopback)."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest

from tests.ground.standin import StandIn, run_standins
from tests.ports import free_port_block
from visswarm_fly.fadar.session import loopback_settings, open_session
from visswarm_fly.mission.loader import parse_mission

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]


def _cli(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "mission", *argv, "--insecure"],
        capture_output=True, text=True, timeout=45,
    )


def test_status_with_nobody_answering_names_the_swarm_and_endpoints() -> None:
    port = free_port_block(2)
    listen, connect = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{port + 1}"
    done = _cli("status", "--wait", "1", "--swarm", "lonely",
                "--zenoh-listen", listen, "--zenoh-connect", connect)
    assert done.returncode == 1, done.stdout + done.stderr
    line = done.stdout.strip().splitlines()[-1]
    assert "no agent answered" in line
    assert "swarm 'lonely'" in line and listen in line and connect in line
    assert "--swarm lonely" in line  # what to check
    assert "Traceback" not in done.stderr


@pytest.mark.asyncio
async def test_resume_prints_each_answer_and_fails_with_the_reasons(tmp_path: Path) -> None:
    mission = parse_mission(
        {"name": "rs", "swarm": {"agents": 2, "radius": 0.5,
                                 "start": {"positions": [[0, 0, 10], [6, 0, 10]]}}},
        "rs.yaml",
    )
    base = free_port_block(2)
    session = await asyncio.to_thread(open_session, loopback_settings(base, 1, 1))
    refusal = "unsafe: own position stale 0.80 s"
    standins = [
        StandIn(1, mission, "rs", state="failsafe", last_error="offboard lost"),
        StandIn(2, mission, "rs", state="failsafe", answers={"resume": (False, refusal)}),
    ]
    stop = asyncio.Event()
    serving = asyncio.create_task(run_standins(session, standins, stop))
    connect = ("--swarm", "rs", "--wait", "3", "--zenoh-connect", f"tcp/127.0.0.1:{base + 1}")
    try:
        everyone = await asyncio.to_thread(_cli, "resume", *connect)
        one = await asyncio.to_thread(_cli, "resume", "1", *connect)
    finally:
        stop.set()
        await serving
        await asyncio.to_thread(session.close)
    assert everyone.returncode == 1, everyone.stdout + everyone.stderr
    assert everyone.stdout.splitlines() == [
        "agent 1: resume accepted", f"agent 2: resume refused: {refusal}"
    ]
    assert one.returncode == 0, one.stdout + one.stderr
    assert one.stdout.splitlines() == ["agent 1: resume accepted"]
    assert [c.kind for c in standins[0].commands] == ["resume", "resume"]
    assert [(c.kind, c.target) for c in standins[1].commands] == [("resume", "all")]
