"""`kill -USR2` makes any `visswarm-fly` process write its threads' stacks and go on."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.ports import AGENT, free_port_block

pytestmark = pytest.mark.integration


def _catches(pid: int, sig: int) -> bool:
    status = Path(f"/proc/{pid}/status").read_text().splitlines()
    caught = next(line.split(":\t", 1)[1] for line in status if line.startswith("SigCgt:"))
    return bool(int(caught, 16) & (1 << (sig - 1)))


def test_sigusr2_writes_the_stacks_and_the_process_goes_on(tmp_path: Path) -> None:
    base = free_port_block(48, *AGENT)
    stderr = tmp_path / "sitl.stderr"
    with stderr.open("wb") as err:
        process = subprocess.Popen(
            [sys.executable, "-m", "visswarm_fly.cli", "sitl", "--count", "1",
             "--base-port", str(base)],
            stdout=subprocess.DEVNULL, stderr=err)
        try:
            # Until its handlers are in (a SIGUSR2 or SIGTERM before would end it; SIGTERM's
            # comes last, once the fleet runs): /proc's caught signals.
            end = time.monotonic() + 90.0
            while not all(_catches(process.pid, s) for s in (signal.SIGUSR2, signal.SIGTERM)):
                assert process.poll() is None, stderr.read_text()
                assert time.monotonic() < end, "SIGUSR2 or SIGTERM never caught"
                time.sleep(0.1)
            process.send_signal(signal.SIGUSR2)
            end = time.monotonic() + 30.0
            while "most recent call first" not in stderr.read_text(errors="replace"):
                assert time.monotonic() < end, "no stacks on stderr"
                time.sleep(0.2)
            time.sleep(1.0)
            assert process.poll() is None  # it goes on
            assert "in main" in stderr.read_text(errors="replace")  # cli.main on the stack
            process.send_signal(signal.SIGTERM)
            assert process.wait(30.0) == 0
        finally:
            if process.poll() is None:
                process.kill()
                process.wait(10.0)
