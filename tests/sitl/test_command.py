"""`visswarm-fly sitl` as a process: serves MAVLink, Ctrl-C stops it cleanly, bad input
is one line and exit status 2; the fleet file is parsed strictly."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.sitl.helpers import MavClient, free_base_port
from visswarm_fly.errors import InputError
from visswarm_fly.sitl.fleet_config import load_fleet_file, parse_fleet

REPO = Path(__file__).resolve().parents[2]
# The real console entry point (`visswarm-fly` = visswarm_fly.cli:main).
SITL = [sys.executable, "-m", "visswarm_fly.cli", "sitl"]


@pytest.mark.integration
@pytest.mark.timeout(60)
def test_sitl_process_serves_two_vehicles_and_stops_on_ctrl_c(tmp_path: Path) -> None:
    base = free_base_port(2)
    process = subprocess.Popen([*SITL, "--count", "2", "--base-port", str(base),
                                "--tlog-dir", str(tmp_path)],
                               stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        clients = [MavClient(f"udpin:127.0.0.1:{base + i}") for i in range(2)]
        try:
            for i, client in enumerate(clients):
                assert client.heartbeat(i + 1, timeout=10.0) is not None
        finally:
            for client in clients:
                client.close()
    finally:
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=10)
    assert process.returncode == 0, err
    assert "stopped 2 vehicle(s) cleanly" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["vehicle1.tlog", "vehicle2.tlog"]


@pytest.mark.integration
def test_standalone_module_entry_point_matches_the_subcommand(tmp_path: Path) -> None:
    path = tmp_path / "fleet.yaml"
    path.write_text("count: 0\n")
    result = subprocess.run([sys.executable, "-m", "visswarm_fly.sitl", "--fleet", str(path)],
                            capture_output=True, text=True, cwd=REPO, timeout=30)
    assert result.returncode == 2
    assert result.stderr.strip() == f"visswarm-fly sitl: {path}: count: must be >= 1, got 0"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("count: 0\n", "count: must be >= 1"),
        ("wind: {steady: [1, 2]}\n", "wind.steady: expected [north, east, down]"),
        ("params: {MIS_TAKEOFF_ALT: 500}\n", "params.MIS_TAKEOFF_ALT: must be in [0, 80]"),
        ("params: {NOPE: 1}\n", "params.NOPE: unknown key"),
        ("homes: [{lat: 50.0}]\n", "homes[0].lon: missing"),
        ("colour: red\n", "colour: unknown key"),
        ("origin: {lat: 95, lon: 0}\n", "origin: lat must be in [-90, 90]"),
        ("lag: .nan\n", "lag: must be finite"),
        ("count: [\n", "line 2: not valid YAML"),
    ],
)
def test_bad_fleet_file_is_one_line_naming_file_and_field(tmp_path: Path, content: str,
                                                          message: str) -> None:
    path = tmp_path / "fleet.yaml"
    path.write_text(content)
    with pytest.raises(InputError) as caught:
        load_fleet_file(path)
    assert str(caught.value).startswith(f"{path}: {message}")


@pytest.mark.integration
def test_bad_fleet_file_exits_2_with_one_line(tmp_path: Path) -> None:
    path = tmp_path / "fleet.yaml"
    path.write_text("spacing: -1\n")
    result = subprocess.run([*SITL, "--fleet", str(path)], capture_output=True, text=True,
                            cwd=REPO, timeout=30)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"visswarm-fly sitl: {path}: spacing: must be >= 0, got -1"]


def test_default_fleet_file_and_homes() -> None:
    config = load_fleet_file(REPO / "sitl" / "fleet.yaml")
    assert config.count == 1 and config.origin.lat == 50.0764 and config.spacing == 6.0
    custom = parse_fleet({"homes": [{"north": 3.0, "east": 0.0}, {"lat": 50.0, "lon": 14.0}],
                          "outputs": ["127.0.0.1:14550"], "params": {"COM_OF_LOSS_T": 0.5}},
                         Path("x.yaml"))
    assert custom.count == 2 and custom.outputs == (("127.0.0.1", 14550),)
    assert custom.home_of(1).lat == 50.0 and custom.home_of(0).lat > 50.0764
    assert custom.home_of(2).lon > custom.origin.lon  # beyond the list: the row continues
    assert dict(custom.params) == {"COM_OF_LOSS_T": 0.5}
