"""An operator's one-shot command during a secured rehearsal: `mission land` from another
terminal (signed with the ground key by a process of its own) ends the mission; the flight
record has the command, its sender and both agents' answers; outcome `landed by operator`,
exit status 4; pre-flight every drop counter read 0, and nothing was dropped as forged."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tests.rehearsal.flight import fault_mission
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.rehearsal.operator import operator_command
from visswarm_fly.rehearsal.runner import Rehearsal

pytestmark = pytest.mark.timeout(300)


def test_a_land_from_another_terminal_is_in_the_record_and_the_outcome(tmp_path: Path) -> None:
    data = fault_mission(2, "operator-lands")
    data["steps"] = [{"at": 300.0, "land": {"agents": "all"}}]
    # secured: the agents take a mission only with a geofence
    data["flight"]["geofence"] = {"min": [-50.0, -50.0, -1.0], "max": [50.0, 50.0, 30.0]}
    out = tmp_path / "run"
    rehearsal = Rehearsal(parse_mission(data, "operator-lands.yaml"),
                          yaml.safe_dump(data, sort_keys=False), out, secure=True,
                          actions=(operator_command(3.0, "land"),))
    summary = rehearsal.run()
    assert summary["outcome"] == "landed by operator", summary["outcome"]
    assert summary["exit_status"] == 4 and summary["landed"] and summary["disarmed"]
    lands = [c for c in summary["commands"] if c["kind"] == "land"]
    assert len(lands) == 1 and lands[0]["sender"] == "cli" and not lands[0]["own"], lands
    assert lands[0]["target"] == "all" and lands[0]["t"] > 0.0
    assert lands[0]["acks"] == {
        "1": {"accepted": True, "reason": ""}, "2": {"accepted": True, "reason": ""}
    }
    text = (out / "ground.log").read_text()
    assert "command land to all from cli (another process)" in text
    assert "agent 1: land from cli accepted" in text and "agent 2: land from cli accepted" in text
    assert "outcome: landed by operator (exit status 4)" in text
    dropped = summary["preflight_dropped"]
    assert len(dropped) == 2 and not any(n for d in dropped.values() for n in d.values()), dropped
    (answered,) = rehearsal.operator.answers
    assert answered.answer.ok, answered
    assert "agent 1: land accepted" in (out / "operator.log").read_text()
    for reason in ("bad_signature", "unknown_signer", "wrong_signer", "replayed"):
        assert not any(reason in str(d) for d in summary["agents_dropped"].values())
