"""The dashboard's pure parts: the button presses it accepts, the address, the step marks,
the snapshot's JSON (no NaN), and the refusals of a bad --dashboard (exit 2, one line)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tests.cli.invoke import assert_refused, invoke
from visswarm_fly.dashboard.serving import dashboard_url, parse_address
from visswarm_fly.errors import InputError
from visswarm_fly.ground.operator_requests import DashboardCommand, parse_command
from visswarm_fly.ground.snapshot import AgentSnapshot, Snapshot, as_json, step_statuses

IDS = (1, 2, 3)


def test_button_presses_accepted_and_refused() -> None:
    assert parse_command({"action": "land", "agent": "all"}, IDS) == DashboardCommand(
        "land", IDS, True
    )
    assert parse_command({"action": "hold", "agent": 2}, IDS) == DashboardCommand(
        "hold", (2,), False
    )
    bad = [None, [], {"action": "land"}, {"action": "fly", "agent": 1},
           {"action": "land", "agent": 9}, {"action": "land", "agent": True},
           {"action": "land", "agent": "1"}, {"action": "land", "agent": 1, "x": 0}]
    for body in bad:
        assert isinstance(parse_command(body, IDS), str), body


def test_addresses() -> None:
    assert parse_address("8080") == ("127.0.0.1", 8080)  # loopback unless told
    assert parse_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    assert dashboard_url("[::1]:9000", "t") == "http://[::1]:9000/?token=t"
    for bad in ("", "x", "host:", "127.0.0.1:0", "127.0.0.1:70000"):
        with pytest.raises(InputError):
            parse_address(bad)


def test_step_marks() -> None:
    assert step_statuses(4, 0) == ["next", "waiting", "waiting", "waiting"]
    assert step_statuses(4, 2) == ["fired", "running", "next", "waiting"]
    assert step_statuses(2, 2) == ["fired", "running"]


def test_the_snapshot_json_has_no_nan() -> None:
    agent = AgentSnapshot(1, "swarm", "OFFBOARD", True, True, True, False, 6, None,
                          (math.nan, 0.0, 5.0), 0.1, math.inf, {"invalid": 2}, "")
    snapshot = Snapshot("m", "mission", 1.0, False, 0.5, (agent,), (), (), {})
    text = json.dumps(as_json(snapshot), allow_nan=False)
    assert json.loads(text)["agents"][0]["position"] == [None, 0.0, 5.0]


def test_a_bad_dashboard_address_exits_2() -> None:
    for argv in (["mission", "run", "m.yaml", "--insecure", "--dashboard", "nope"],
                 ["demo", "--dashboard", "1:2:x"]):
        line = assert_refused(invoke(argv), argv)
        assert "--dashboard" in line


def test_a_dashboard_port_in_use_exits_2_before_anything_flies(tmp_path: Path) -> None:
    import socket

    from tests.ports import DASHBOARD, free_port_block

    root = Path(__file__).resolve().parents[2]
    port = free_port_block(1, *DASHBOARD)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", port))
        taken.listen()
        argv = ["mission", "run", str(root / "mission" / "demo.yaml"), "--insecure",
                "--out", str(tmp_path / "run"), "--dashboard", f"127.0.0.1:{port}"]
        outcome = invoke(argv, timeout=60.0)
    assert outcome.code == 2 and "Traceback" not in outcome.err, outcome
    assert "--insecure" in outcome.err_lines[0]  # the warning of every insecure start
    assert outcome.err_lines[1:] == [outcome.err_lines[-1]] and "cannot listen" in outcome.err
