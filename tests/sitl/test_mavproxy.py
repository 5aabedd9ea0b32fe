"""A scripted, non-interactive MAVProxy session arms a stub vehicle and takes it off."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.sitl.helpers import free_base_port
from visswarm_fly.sitl import Fleet, FlightMode

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy (a test dependency) not installed")
def test_scripted_mavproxy_arms_and_takes_off(tmp_path: Path) -> None:
    base = free_base_port(1)
    with Fleet(count=1, base_port=base) as fleet:
        vehicle = fleet.vehicles[0]
        # udpout to the vehicle's ground-station port: the --cmd commands leave at once
        # (to system 0 = broadcast, which the vehicle takes) and the vehicle answers us.
        process = subprocess.Popen(
            [sys.executable, str(MAVPROXY), f"--master=udpout:127.0.0.1:{base + 40}",
             "--non-interactive", f"--state-basedir={tmp_path}",
             "--default-modules=cmdlong,arm,mode", "--cmd=arm throttle; takeoff 3"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path,
            env={**os.environ, "MAVLINK20": "1"})
        try:
            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline:
                state = vehicle.state
                if state.mode is FlightMode.LOITER and state.position[2] < -2.3:
                    break
                time.sleep(0.2)
            state = vehicle.state
            assert state.armed and not state.landed
            assert state.mode is FlightMode.LOITER  # TAKEOFF hands over to LOITER at altitude
            assert state.position[2] == pytest.approx(-2.5, abs=0.2)
            assert state.stats["messages_in"] >= 2 and state.stats.get("dropped", 0) == 0
        finally:
            process.send_signal(signal.SIGTERM)
            try:
                output, _ = process.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                output, _ = process.communicate()
    assert "COMPONENT_ARM_DISARM: ACCEPTED" in output
    assert "NAV_TAKEOFF: ACCEPTED" in output
    assert "Mode TAKEOFF" in output or "Mode LOITER" in output
    assert (tmp_path / "mav.tlog").exists()  # MAVProxy logged the session itself
