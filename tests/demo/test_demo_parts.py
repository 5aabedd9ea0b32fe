"""The demo's pure parts: the mission scaled to N agents, the port choice, the verdict."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from visswarm_fly.demo.orchestra import verdict
from visswarm_fly.demo.scaled import default_demo_mission, scaled_mission_text
from visswarm_fly.errors import InputError
from visswarm_fly.launch.ports import SITL_LISTEN_OFFSET, mavlink_base, zenoh_base
from visswarm_fly.mission.loader import load_mission


@pytest.mark.parametrize("agents", [1, 3, 5, 7])
def test_demo_mission_scaled_to_n_agents_loads(tmp_path: Path, agents: int) -> None:
    path = tmp_path / "m.yaml"
    path.write_text(scaled_mission_text(default_demo_mission(), agents))
    mission = load_mission(path)
    assert mission.swarm.agents == agents
    assert [p[0] for p in mission.swarm.start_positions] == [6.0 * k for k in range(agents)]
    for step in mission.steps:
        assert step.action.agents and max(step.action.agents) <= agents
    names = [step.name for step in mission.steps]
    assert names[0] == "hold the row" and names[-1] == "land"
    if agents == 1:  # nobody left to release: that step and its trigger are dropped
        assert "release 2 and 4" not in names


def test_a_grid_start_cannot_be_scaled(tmp_path: Path) -> None:
    path = tmp_path / "grid.yaml"
    grid = "{grid: {shape: [2, 2, 1], spacing: 6.0}}"
    path.write_text(f"name: g\nswarm: {{agents: 4, radius: 0.5, start: {grid}}}\n")
    assert scaled_mission_text(path, 4) == path.read_text()
    with pytest.raises(InputError, match="positions"):
        scaled_mission_text(path, 3)


def test_ports_are_free() -> None:
    mav = mavlink_base(3)
    for port in [mav + i for i in range(3)] + [mav + SITL_LISTEN_OFFSET + i for i in range(3)]:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("0.0.0.0", port))
    zen = zenoh_base(4, range(mav, mav + 50))
    assert not set(range(zen, zen + 4)) & set(range(mav, mav + 50))


def test_verdict() -> None:
    good = {"pairs_below_3m": 0, "landed": True, "disarmed": True}
    assert verdict(good) == (True, [])
    assert verdict({**good, "pairs_below_3m": 2}) == (False, ["pairs below 3 m: 2"])
    assert verdict({**good, "landed": False, "disarmed": False})[1] == [
        "not everyone landed",
        "not everyone disarmed",
    ]


def test_demo_nodes_are_secured_on_the_loopback_layout(tmp_path: Path) -> None:
    from visswarm_fly.demo.orchestra import make_demo_keys
    from visswarm_fly.launch.ports import zenoh_args

    root = make_demo_keys(tmp_path, 2)
    assert root == tmp_path / "keys"
    assert sorted(p.name for p in root.iterdir()) == ["agent-1", "agent-2", "ground", "master"]
    names = sorted(p.name for p in (root / "master").iterdir())
    assert names == ["agent-1.key", "agent-1.pem", "agent-2.key", "agent-2.pem", "ca.key",
                     "ca.pem", "ground.key", "ground.pem"]
    certificates = ["agent-1.pem", "agent-2.pem", "ca.pem", "ground.pem"]
    for node in ("ground", "agent-1", "agent-2"):  # each node's own: its key only
        own = sorted(p.name for p in (root / node).iterdir())
        assert own == sorted([*certificates, f"{node}.key"]), own
    keys = [p for p in root.rglob("*.key")]
    assert keys and all(p.stat().st_mode & 0o077 == 0 for p in keys)
    assert all(p.stat().st_mode & 0o077 == 0 for p in (root, *root.iterdir()))
    ground = zenoh_args(7000, 0, 2, root / "ground")
    assert ground == ["--zenoh-listen", "tls/127.0.0.1:7000",
                      "--zenoh-connect", "tls/127.0.0.1:7001",
                      "--zenoh-connect", "tls/127.0.0.1:7002",
                      "--keys", str(root / "ground")]
    agent = zenoh_args(7000, 2, 2, root / "agent-2")
    assert agent[:2] == ["--zenoh-listen", "tls/127.0.0.1:7002"]
    assert agent[-2:] == ["--keys", str(root / "agent-2")]
    insecure = zenoh_args(7000, 1, 2)
    assert insecure[:2] == ["--zenoh-listen", "tcp/127.0.0.1:7001"]
    assert insecure[-1] == "--insecure" and "--keys" not in insecure
