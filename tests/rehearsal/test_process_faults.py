"""Process faults, rehearsed at the shipped timeouts: an agent SIGKILLed in flight, the
ground station lost. The same reactions the real processes have (docs/agent.md's
failsafe table); on virtual time, so the timings are asserted to the tick."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from tests.rehearsal.test_rehearse import _landed, _rehearse

pytestmark = pytest.mark.timeout(300)
KILLED_AT = 20.0  # s of mission time


def _events(run: Path, agent: int, name: str) -> list[dict[str, Any]]:
    (log,) = (run / "agents").glob(f"agent-{agent}-*.jsonl")
    events = [json.loads(line) for line in log.read_text().splitlines()]
    return [e for e in events if e["event"] == name]


def _mission_t0(run: Path) -> float:
    """The agents' monotonic time of mission time 0 (their swarm on)."""
    return min(e["mono"] for e in _events(run, 1, "effect") if e["effect"] == "SwarmOn")


def test_sigkill_agent_autopilot_holds_in_place_and_peers_draw_it(tmp_path: Path) -> None:
    run = tmp_path / "run"
    summary = _rehearse(run, f"kill:3@{KILLED_AT:g}")
    (fault,) = summary["faults"]
    killed = _mission_t0(run) + KILLED_AT
    for peer in (1, 2, 4, 5):
        silent = _events(run, peer, "silent_peers")
        assert silent[0]["ids"] == [3], (peer, silent)
        # forgotten as a live peer at once (its token went with its session) or within
        # peer_timeout (0.5 s), and drawn where it was last heard from then on
        assert silent[0]["mono"] - killed < 0.5, (peer, silent[0])
    before, held = fault["at_start"]["3"], fault["5_s_later"]["3"]
    assert held["armed"] and not held["on_ground"] and held["position"][2] > 3.0, held
    assert held["vehicle_mode"] == "POSCTL"  # COM_OF_LOSS_T, then COM_OBL_RC_ACT's hold
    moved = math.dist(before["position"][:2], held["position"][:2])
    assert moved < 3.0, (before, held)
    assert summary["pairs_below_3m"] == 0
    assert summary["agent_exit"] == {"1": 0, "2": 0, "3": "killed", "4": 0, "5": 0}
    _landed(summary)


def test_ground_station_lost_agents_hold_then_land(tmp_path: Path) -> None:
    run = tmp_path / "run"
    summary = _rehearse(run, f"ground@{KILLED_AT:g}+40")
    lost = _mission_t0(run) + KILLED_AT
    for agent in range(1, 6):
        safety = _events(run, agent, "safety")
        hold, land = safety[0], safety[1]
        # ground_hold_after 5 s, ground_land_after 20 s of silence, from the last command or
        # heartbeat heard (2 Hz): up to 0.5 s before the cut, plus a control tick
        assert hold["state"] == "hold" and hold["reason"] == "ground station silent for 5.0 s"
        assert 4.5 <= hold["mono"] - lost <= 5.1, hold
        assert land["state"] == "landing"
        assert land["reason"] == "ground station silent for 20.0 s"
        assert 19.5 <= land["mono"] - lost <= 20.1, land
    assert summary["pairs_below_3m"] == 0
    assert summary["agent_exit"] == {str(k): 0 for k in range(1, 6)}
    _landed(summary)
