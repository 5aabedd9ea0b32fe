"""One-shot ground commands as real processes on real Zenoh (loopback)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.ports import free_port_block

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]


def _cli(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "mission", *argv],
        capture_output=True, text=True, timeout=45,
    )  # fmt: skip


def test_status_with_nobody_answering_names_the_swarm_and_endpoints() -> None:
    port = free_port_block(2)
    listen, connect = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{port + 1}"
    done = _cli("status", "--wait", "1", "--swarm", "lonely",
                "--zenoh-listen", listen, "--zenoh-connect", connect)  # fmt: skip
    assert done.returncode == 1, done.stdout + done.stderr
    line = done.stdout.strip().splitlines()[-1]
    assert "no agent answered" in line
    assert "swarm 'lonely'" in line and listen in line and connect in line
    assert "--swarm lonely" in line  # what to check
    assert "Traceback" not in done.stderr
