"""Ctrl-C stops a run cleanly and still writes what was simulated; the progress bar."""

from __future__ import annotations

import io
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.sim.missions import mission_data, write_mission
from visswarm_fly.sim.progress import ProgressBar


@pytest.mark.integration
def test_ctrl_c_stops_cleanly_and_writes_the_run(tmp_path: Path) -> None:
    path = write_mission(tmp_path / "m.yaml", mission_data(sim={"duration": 3600.0}))
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "visswarm_fly.cli", "sim", str(path), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60.0
        trajectory = out / "trajectory.csv"
        while time.monotonic() < deadline:
            if trajectory.exists() and trajectory.stat().st_size > 20_000:
                break
            time.sleep(0.1)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60.0)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "(interrupted)" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["end"] == "interrupted"
    rows = np.loadtxt(trajectory, delimiter=",", skiprows=1)  # every line whole
    assert rows.shape[1] == 8 and len(rows) > 100
    assert summary["duration"] == pytest.approx(rows[-1, 0], abs=1e-4)
    assert (out / "metrics.png").exists() and (out / "trajectory.png").exists()


def test_progress_bar_draws_only_on_a_terminal() -> None:
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    piped = io.StringIO()
    bar = ProgressBar("m", stream=piped)
    bar(5.0, 10.0)
    bar.finish()
    assert piped.getvalue() == ""
    terminal = Terminal()
    bar = ProgressBar("m", stream=terminal)
    bar(5.0, 10.0)
    text = terminal.getvalue()
    assert "5.0/10 s" in text and "x real time" in text and "#" * 15 in text
    bar.finish()
    assert terminal.getvalue().endswith("\r\033[K")


def test_first_ctrl_c_is_a_request_a_second_one_raises() -> None:
    import os

    from visswarm_fly.sim.interrupt import StopRequest

    before = signal.getsignal(signal.SIGINT)
    with StopRequest() as stop:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # the handler runs at the next bytecode boundary
        assert stop.requested
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.01)
    assert signal.getsignal(signal.SIGINT) is before
