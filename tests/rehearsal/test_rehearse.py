"""`visswarm-fly rehearse`: the demo through the agents', ground station's and vehicle
model's own code on virtual time; deterministic; each fault's documented reaction."""

from __future__ import annotations

import gc
import json
from pathlib import Path
from typing import Any

import pytest

from tests.cli.invoke import assert_refused, invoke
from visswarm_fly.mission.faults import Fault, parse_fault

pytestmark = pytest.mark.timeout(300)
SAME = ("trajectory.csv", "metrics.csv", "summary.json", "ground.log")


def _rehearse(out: Path, *faults: str) -> dict[str, Any]:
    argv = ["rehearse", "demo", "--out", str(out), *[f"--fault={f}" for f in faults]]
    outcome = invoke(argv, timeout=240.0)
    assert "Traceback" not in outcome.err, outcome.err
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    assert summary["source"] == "rehearsal"
    return summary


def _landed(summary: dict[str, Any]) -> None:
    for agent, v in summary["vehicles"].items():
        assert v["on_ground"] and not v["armed"], (agent, v)


def test_the_demo_rehearses_completely_and_the_same_twice(tmp_path: Path) -> None:
    frozen = gc.get_freeze_count()  # an in-process `sim` earlier in this pytest freezes its own
    first = _rehearse(tmp_path / "a")
    _rehearse(tmp_path / "b")
    # many agents in one process: the rehearsal freezes no heap (agent/heap.py)
    assert gc.get_freeze_count() == frozen
    for name in SAME:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    logs = sorted(p.name for p in (tmp_path / "a" / "agents").glob("*.jsonl"))
    assert len(logs) == 5
    for name in logs:
        a, b = (tmp_path / d / "agents" / name for d in ("a", "b"))
        assert a.read_bytes() == b.read_bytes(), name
    assert first["outcome"] == "completed" and first["exit_status"] == 0
    assert [s["name"] for s in first["steps_fired"]] == [
        "hold the row", "shared goal", "release 2 and 4", "leaders lead back", "all home",
        "land"]
    assert first["steps_fired"][2]["how"] == first["steps_fired"][5]["how"] == "condition"
    assert first["pairs_below_3m"] == 0 and first["refused"] == []
    assert first["agent_exit"] == {str(k): 0 for k in range(1, 6)}
    _landed(first)


def test_a_killed_agent_s_vehicle_holds_and_its_peers_draw_it(tmp_path: Path) -> None:
    summary = _rehearse(tmp_path / "run", "kill:2@20")
    assert len(summary["steps_fired"]) == 6  # the others' mission completed
    assert summary["pairs_below_3m"] == 0
    (fault,) = summary["faults"]
    assert fault["at_start"]["2"]["vehicle_mode"] == "OFFBOARD"
    assert fault["5_s_later"]["2"]["process"] == "dead"
    assert fault["5_s_later"]["2"]["vehicle_mode"] == "POSCTL"  # COM_OF_LOSS_T, then hold
    assert summary["vehicles"]["2"]["events"]["offboard_lost"] == 1
    assert summary["agent_exit"]["2"] == "killed"
    for peer in (1, 3, 4, 5):  # drawn where it was last heard (silent_peer_hold)
        (log,) = (tmp_path / "run" / "agents").glob(f"agent-{peer}-*.jsonl")
        events = [json.loads(line) for line in log.read_text().splitlines()]
        silent = [e for e in events if e["event"] == "silent_peers"]
        assert silent and silent[0]["ids"] == [2], (peer, silent[:2])
    assert summary["landed_by_pilot"][0]["agent"] == 2  # the pilot lands the orphan
    _landed(summary)


@pytest.mark.parametrize(
    ("spec", "when", "state", "reason"),
    [
        ("link:2@20+3", "at_end", "failsafe", "autopilot link lost"),
        ("link:2@20+3", "5_s_later", "hold", "autopilot link back: airborne, holding"),
        ("ground@20+8", "at_end", "hold", "ground station silent for 5.0 s"),
        ("restart:4@20", "5_s_later", "failsafe", "agent started with its vehicle in the air"),
    ],
)
def test_each_fault_s_reaction_is_the_documented_one(
    tmp_path: Path, spec: str, when: str, state: str, reason: str
) -> None:
    summary = _rehearse(tmp_path / "run", spec)
    (fault,) = summary["faults"]
    seen = fault[when]
    agent = spec.split(":")[1].split("@")[0] if ":" in spec else "1"
    assert seen[agent]["state"] == state, seen
    assert seen[agent]["reason"].startswith(reason), seen
    _landed(summary)


def test_fault_specs() -> None:
    assert parse_fault("kill:2@20") == Fault("kill:2@20", "kill", (2,), at=20.0)
    assert parse_fault("freeze:3@12.5+4") == Fault("freeze:3@12.5+4", "freeze", (3,), at=12.5,
                                                   duration=4.0)
    p = parse_fault("partition:1,2/3,4,5@30+10")
    assert p.groups == ((1, 2), (3, 4, 5)) and p.at == 30.0 and p.duration == 10.0
    for bad in ("kill:2", "freeze:3@5", "partition:1,2@5+1", "partition:1,2/2,3@5+1",
                "ground@5+0", "explode:1@2"):
        with pytest.raises(ValueError):
            parse_fault(bad)
    with pytest.raises(ValueError, match="agent 9 is not in the mission"):
        parse_fault("kill:9@1", (1, 2, 3))


def test_a_bad_fault_is_refused_in_one_line(tmp_path: Path) -> None:
    argv = ["rehearse", "demo", "--out", str(tmp_path / "r"), "--fault", "kill:9@5"]
    line = assert_refused(invoke(argv), argv)
    assert "--fault: 'kill:9@5': agent 9 is not in the mission" in line


def test_a_mission_may_list_its_faults(tmp_path: Path) -> None:
    from tests.sim.missions import mission_data, write_mission
    from visswarm_fly.mission.briefing import brief
    from visswarm_fly.mission.loader import load_mission

    data = mission_data(faults=["kill:2@20", "partition:1/2,3@5+2"])
    mission = load_mission(write_mission(tmp_path / "m.yaml", data))
    assert mission.faults == ("kill:2@20", "partition:1/2,3@5+2")
    assert any(line.startswith("faults (`visswarm-fly rehearse` injects them")
               for line in brief(mission).lines)
    bad = write_mission(tmp_path / "bad.yaml", mission_data(faults=["kill:7@1"]))
    line = assert_refused(invoke(["check", str(bad)]), ["check", str(bad)])
    assert "bad.yaml: faults[0]: 'kill:7@1': agent 7 is not in the mission" in line


def test_a_secured_rehearsal_signs_and_checks_every_message(tmp_path: Path) -> None:
    out = tmp_path / "run"
    outcome = invoke(["rehearse", "demo", "--out", str(out), "--secure"], timeout=240.0)
    assert outcome.code == 0, outcome
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "completed" and summary["pairs_below_3m"] == 0
    assert sorted(p.name for p in (out / "keys").glob("*.pem")) == [
        "agent-1.pem", "agent-2.pem", "agent-3.pem", "agent-4.pem", "agent-5.pem", "ca.pem",
        "ground.pem"]
    dropped = summary["agents_dropped"]
    for reason in ("bad_signature", "unknown_signer", "wrong_signer", "replayed", "revoked"):
        assert not any(reason in str(d) for d in dropped.values()), dropped
    (log,) = (out / "agents").glob("agent-1-*.jsonl")
    start = json.loads(log.read_text().splitlines()[0])
    assert start["event"] == "start" and start["secured"] is True
