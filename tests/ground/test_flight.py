"""The demo interrupted: SITL stub, onboard agent and ground station as separate processes,
real MAVSDK, real Zenoh on loopback; Ctrl-C reaches them as a user's would (the whole flight
flown for real: tests/parity; the ground station lost, and an operator's land from another
terminal: tests/rehearsal)."""

from __future__ import annotations

import csv
import json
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


def _processes_mentioning(text: str) -> list[str]:
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            args = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in args:
            found.append(f"{cmdline.parent.name}: {args[:120]}")
    return found


@pytest.mark.timeout(150)
def test_demo_interrupted_lands_and_leaves_no_process(tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    demo = subprocess.Popen(
        [sys.executable, "-m", "visswarm_fly.cli", "demo", "--agents", "1",
         "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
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
    assert [p for c in commands for p in _processes_mentioning(c)] == []
