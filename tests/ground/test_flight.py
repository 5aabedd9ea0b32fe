"""Whole-system flights: SITL stub, onboard agents and ground station as separate processes,
real MAVSDK, real Zenoh on loopback (ports randomised in 6000-9999)."""

from __future__ import annotations

import asyncio
import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.ground.flight_logs import assert_no_traceback
from tests.ports import free_port_block
from visswarm_fly.demo.orchestra import SITL_LISTEN_OFFSET, _zenoh_args
from visswarm_fly.demo.processes import ProcessGroup
from visswarm_fly.fadar.session import loopback_settings, open_session
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.mission.loader import load_mission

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


@pytest.mark.timeout(240)
def _demo_for_a_shared_machine(tmp_path: Path) -> Path:
    """mission/demo.yaml with the loaded-machine timeouts of the other flight tests
    (tests/agent/harness.py): the suite flies beside its other lane (tests/lanes.py), and a
    0.3 s scheduling gap of two busy cores is the machine, not the demo (the shipped 0.2 s
    watchdog held all three agents at once so)."""
    import yaml

    repo = Path(__file__).resolve().parents[2]
    data = yaml.safe_load((repo / "mission" / "demo.yaml").read_text(encoding="utf-8"))
    data["flight"] = {**data.get("flight", {}), "stall_timeout": 1.0, "pose_timeout": 1.0}
    path = tmp_path / "demo.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def test_demo_with_three_agents_flies_safely(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "demo", "--agents", "3",
         "--mission", str(_demo_for_a_shared_machine(tmp_path)), "--out", str(out)],
        capture_output=True, text=True, timeout=230,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "flight safe: yes" in done.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pairs_below_3m"] == 0 and summary["landed"] and summary["disarmed"]
    assert summary["agents"] == 3 and summary["outcome"] == "completed"
    assert summary["exit_status"] == 0
    assert_no_traceback(out)  # no `write to closed file` from late pose callbacks, or any other
    # Pre-flight, nothing was dropped anywhere (the station's own hand-out included).
    assert summary["preflight_dropped"] == {"1": {}, "2": {}, "3": {}} or all(
        not any(d.values()) for d in summary["preflight_dropped"].values()
    ), summary["preflight_dropped"]
    assert len(summary["preflight_dropped"]) == 3
    for name in ("trajectory.csv", "metrics.csv", "metrics.png", "mission.yaml"):
        assert (out / name).is_file()
    fired = {s["name"]: s for s in summary["steps_fired"]}
    # A watchdog that held an agent is a failed demo, never a skipped check (issue 8): the
    # agent warms its compiled controller up before it is ready, so swarm on costs no stall.
    assert not any("watchdog" in e for e in summary["agent_errors"].values()), summary[
        "agent_errors"
    ]
    assert list(fired) == [
        "hold the row",
        "shared goal",
        "release 2 and 4",
        "leaders lead back",
        "all home",
        "land",
    ]
    # The centre of mass reached each target: both `until` steps fired on their condition.
    assert fired["release 2 and 4"]["how"] == "condition"
    assert fired["land"]["how"] == "condition"
    metrics = _rows(out / "metrics.csv")
    com_at = {
        name: min(metrics, key=lambda r: abs(r["t"] - fired[name]["time"]))
        for name in ("release 2 and 4", "land")
    }
    assert (
        np.hypot(
            com_at["release 2 and 4"]["com_x"] - 12.0, com_at["release 2 and 4"]["com_y"] - 30.0
        )
        < 2.0
    )
    assert np.hypot(com_at["land"]["com_x"] - 12.0, com_at["land"]["com_y"] - 0.0) < 2.5
    # The follower (2, released) came back with the leaders (1, 3): it stays close to them.
    trajectory = _rows(out / "trajectory.csv")
    t_release, t_land = fired["release 2 and 4"]["time"], fired["land"]["time"]
    follower = [r for r in trajectory if r["id"] == 2 and t_release <= r["t"] <= t_land]
    assert follower[-1]["y"] < 8.0, "the follower did not come back with the leaders"
    leaders = {
        k: [r for r in trajectory if r["id"] == k and t_release <= r["t"] <= t_land] for k in (1, 3)
    }
    for row in follower[::10]:
        nearest = min(
            np.hypot(row["x"] - leader["x"], row["y"] - leader["y"])
            for k in (1, 3)
            for leader in [min(leaders[k], key=lambda r: abs(r["t"] - row["t"]))]
        )
        assert nearest < 15.0


MISSION_GROUND_KILLED = {
    "name": "ground-killed",
    "swarm": {"agents": 2, "radius": 0.5,
              "start": {"positions": [[0.0, 0.0, 5.0], [6.0, 0.0, 5.0]]}},
    "controller": {"response": "planar", "s_att": 3.0, "s_vis": 10.0, "drag": 0.75,
                   "target": {"kp": 0.2, "ki": 0.0, "kd": 0.9, "max": 1.0}},
    "flight": {"takeoff_altitude": 5.0, "ground_hold_after": 1.5, "ground_land_after": 5.0},
    "steps": [{"at": 300.0, "land": {"agents": "all"}}],
}  # fmt: skip


@pytest.mark.timeout(150)
def test_ground_station_killed_agents_hold_then_land(tmp_path: Path) -> None:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION_GROUND_KILLED))
    mission = load_mission(path)
    mav = free_port_block(SITL_LISTEN_OFFSET + 2)
    zen = free_port_block(4)
    group = ProcessGroup(tmp_path / "logs")
    try:
        group.start("sitl", ["sitl", "--count", "2", "--base-port", str(mav)])
        for k in (1, 2):
            url = f"udpin://0.0.0.0:{mav + k - 1}"
            group.start(f"agent-{k}", ["agent", "--id", str(k), "--connect", url, "--swarm", "gk",
                                       "--log-dir", str(tmp_path / "logs"),
                                       *_zenoh_args(zen, k, 3)])  # fmt: skip
        ground = group.start("ground", ["mission", "run", str(path), "--out", str(tmp_path / "run"),
                                        "--swarm", "gk", *_zenoh_args(zen, 0, 3)])  # fmt: skip
        log = tmp_path / "run" / "ground.log"
        deadline = time.monotonic() + 90.0
        while not (log.exists() and "switching the swarm on: done" in log.read_text()):
            assert ground.running and time.monotonic() < deadline, (
                tmp_path / "logs" / "ground.log"
            ).read_text()
            time.sleep(0.2)
        group.signal(ground, signal.SIGKILL)  # no goodbye: the heartbeat just stops
        killed = time.monotonic()
        states = asyncio.run(_watch_states(mission, zen, killed))
        # One-shot commands reach the (landed) swarm: status lists both, release is refused.
        status = _one_shot(["status"], zen)
        assert status.returncode == 0, status.stdout + status.stderr
        assert [line.split()[:2] for line in status.stdout.splitlines()[1:]] == [
            ["1", "idle"], ["2", "idle"]
        ]  # fmt: skip
        release = _one_shot(["release", "--agents", "1"], zen)
        assert release.returncode == 1
        assert "agent 1: release refused: release only with the swarm on" in release.stdout
    finally:
        group.stop_all()
    # The agents heard the last heartbeat up to 0.5 s before the kill: hold after
    # ground_hold_after (1.5 s) and land after ground_land_after (5 s) of silence.
    hold_at = next((t for t, s in states if all(v == "hold" for v in s.values())), None)
    assert hold_at is not None and 0.8 <= hold_at <= 4.5, states
    land_at = next(
        (t for t, s in states if all(v in ("landing", "idle") for v in s.values())), None
    )
    assert land_at is not None and 4.3 <= land_at <= 9.0, states
    assert all(v == "idle" for v in states[-1][1].values()), states[-1]
    assert_no_traceback(tmp_path)


def _one_shot(
    argv: list[str], zen: int, keys: Path | None = None
) -> subprocess.CompletedProcess[str]:
    connect = [a for k in (1, 2) for a in ("--zenoh-connect", f"tcp/127.0.0.1:{zen + k}")]
    security = ["--keys", str(keys)] if keys is not None else ["--insecure"]
    return subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", "mission", *argv, "--swarm", "gk",
         "--wait", "2", *connect, *security],
        capture_output=True, text=True, timeout=30,
    )  # fmt: skip


async def _watch_states(mission, zen: int, killed: float) -> list[tuple[float, dict[int, str]]]:  # type: ignore[no-untyped-def]
    """Listen (as a silent observer: no heartbeat) until both agents are idle again."""
    session = await asyncio.to_thread(open_session, loopback_settings(zen, 3, 3))
    link = GroundLink(session, "gk", mission, asyncio.get_running_loop())
    link.start(heartbeat_hz=None)
    states: list[tuple[float, dict[int, str]]] = []
    try:
        deadline = killed + 60.0
        while time.monotonic() < deadline:
            now = time.monotonic()
            current = {
                i: s.status.state for i, s in link.statuses.items() if now - s.received < 1.5
            }
            if len(current) == 2:
                states.append((now - killed, current))
                if now - killed > 5.0 and all(v == "idle" for v in current.values()):
                    break
            await asyncio.sleep(0.1)
    finally:
        link.close()
        await asyncio.to_thread(session.close)
    return states


MISSION_OPERATOR_LANDS = {**MISSION_GROUND_KILLED, "name": "operator-lands"}


@pytest.mark.timeout(180)
def test_a_land_from_another_terminal_is_in_the_record_and_the_outcome(
    tmp_path: Path, swarm_keys: Path
) -> None:
    """Real SITL, agents and ground station, secured (`--keys`: TLS, access control,
    signatures): a one-shot `mission land` (signed with the ground key, its own boot)
    during the mission ends it; the record has the command, its sender and both agents'
    answers; outcome `landed by operator`, exit status 4; pre-flight every drop counter
    read 0."""
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(MISSION_OPERATOR_LANDS))
    mav = free_port_block(SITL_LISTEN_OFFSET + 2)
    zen = free_port_block(4)
    group = ProcessGroup(tmp_path / "logs")
    run = tmp_path / "run"
    try:
        group.start("sitl", ["sitl", "--count", "2", "--base-port", str(mav)])
        for k in (1, 2):
            url = f"udpin://0.0.0.0:{mav + k - 1}"
            group.start(f"agent-{k}", ["agent", "--id", str(k), "--connect", url, "--swarm", "gk",
                                       "--log-dir", str(tmp_path / "logs"),
                                       *_zenoh_args(zen, k, 3, swarm_keys)])  # fmt: skip
        ground = group.start("ground", ["mission", "run", str(path), "--out", str(run), "--swarm",
                                        "gk", *_zenoh_args(zen, 0, 3, swarm_keys)])  # fmt: skip
        log = run / "ground.log"
        deadline = time.monotonic() + 100.0
        while not (log.exists() and "switching the swarm on: done" in log.read_text()):
            assert ground.running and time.monotonic() < deadline, (
                tmp_path / "logs" / "ground.log"
            ).read_text()
            time.sleep(0.2)
        land = _one_shot(["land"], zen, swarm_keys)
        assert land.returncode == 0, land.stdout + land.stderr
        code = ground.process.wait(90)
    finally:
        group.stop_all()
    summary = json.loads((run / "summary.json").read_text())
    assert code == 4 and summary["outcome"] == "landed by operator", summary
    assert summary["exit_status"] == 4 and summary["landed"] and summary["disarmed"]
    lands = [c for c in summary["commands"] if c["kind"] == "land"]
    assert len(lands) == 1 and lands[0]["sender"] == "cli" and not lands[0]["own"], lands
    assert lands[0]["target"] == "all" and lands[0]["t"] > 0.0
    assert lands[0]["acks"] == {
        "1": {"accepted": True, "reason": ""}, "2": {"accepted": True, "reason": ""}
    }  # fmt: skip
    text = (run / "ground.log").read_text()
    assert "command land to all from cli (another process)" in text
    assert "agent 1: land from cli accepted" in text and "agent 2: land from cli accepted" in text
    assert "outcome: landed by operator (exit status 4)" in text
    assert summary["preflight_dropped"] == {"1": {}, "2": {}} or not any(
        n for counters in summary["preflight_dropped"].values() for n in counters.values()
    ), summary["preflight_dropped"]
    assert len(summary["preflight_dropped"]) == 2
    assert_no_traceback(tmp_path)
