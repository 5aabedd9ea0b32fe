"""The demo interrupted: SITL stub, onboard agent and ground station as separate processes,
real MAVSDK, real Zenoh on loopback; Ctrl-C reaches them as a user's would (the whole flight
flown for real: tests/parity; the ground station lost, and an operator's land from another
terminal: tests/rehearsal)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.ground.flight_logs import assert_no_traceback

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _rows(path: Path) -> list[dict[str, float]]:
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _processes_of(run_dir: Path) -> list[str]:
    """Processes still holding a file of `run_dir` open (every process the demo starts
    writes its output to `<run dir>/logs/<name>.log`) or naming it on their command line.
    Not by command line alone: another test's SITL may run the very same `sitl --count 1
    --base-port 14540` (in a network namespace of its own, tests/net)."""
    found = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            args = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            files = [str((proc / "fd" / fd).readlink()) for fd in os.listdir(proc / "fd")]
        except OSError:  # gone meanwhile, or not ours to read
            continue
        if str(run_dir) in args or any(f.startswith(str(run_dir)) for f in files):
            found.append(f"{proc.name}: {args[:120]}")
    return found


@pytest.mark.timeout(150)
def test_demo_interrupted_lands_and_leaves_no_process(tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    demo = subprocess.Popen(
        [sys.executable, "-m", "visswarm_fly.cli", "demo", "--agents", "1",
         "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        log = out / "ground.log"
        deadline = time.monotonic() + 60.0
        # In the air: the ground station leaves within 5 s, before the vehicle is down,
        # and the demo watches the landing to the end.
        while not (log.exists() and "taking off: done" in log.read_text()):
            assert demo.poll() is None and time.monotonic() < deadline
            time.sleep(0.2)
        demo.send_signal(signal.SIGINT)  # Ctrl-C: the ground station lands everyone
        stdout, stderr = demo.communicate(timeout=100)
    finally:
        if demo.poll() is None:
            demo.kill()
    assert demo.returncode == 1  # not a completed flight
    assert "interrupted" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "aborted" and summary["exit_status"] == 3, stdout
    # The ground station leaves within seconds; the demo watches the landing to the end.
    assert not summary["landed"], "the vehicle was in the air: the station did not wait"
    assert "everyone landed and disarmed after the ground station left: yes" in stdout, stdout
    assert "flight safe: yes" in stdout, stdout
    assert_no_traceback(out)
    commands = [log.read_text().splitlines()[0] for log in (out / "logs").glob("*.log")]
    assert len(commands) == 3  # sitl, agent-1, ground
    assert _processes_of(out) == []
