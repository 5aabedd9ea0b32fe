"""The rehearsal and the simulator agree: each parity mission (tests/parity/missions.py)
rehearsed (the agents', ground station's and vehicle model's own code, at the shipped
timeouts) and simulated with the stub's vehicle settings over five seeds, the median of
three rehearsal seeds held to the parity bounds (tests/parity/bounds.py); and one
lifecycle rule: a target while the swarm is off is refused with the same reason, step and
agents in both."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.parity import missions
from tests.parity.bounds import (
    CANDIDATE_SEEDS,
    SEEDS,
    STEP_TIME,
    assert_parity,
    fired,
    median_run,
)
from tests.parity.flights import simulate
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.rehearsal.runner import Rehearsal

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

MISSIONS: dict[str, Callable[[], dict[str, Any]]] = {
    "demo": missions.demo,
    "leaders-followers": missions.leaders_followers,
    "no-goal": missions.no_goal,
}


def rehearse(data: dict[str, Any], out: Path, seed: int = 0) -> dict[str, Any]:
    text = yaml.safe_dump(data, sort_keys=False)
    mission = parse_mission(data, f"{data['name']}.yaml")
    return Rehearsal(mission, text, out, seed=seed).run()


@pytest.mark.parametrize("name", sorted(MISSIONS))
def test_the_rehearsal_flies_what_the_simulator_simulated(tmp_path: Path, name: str) -> None:
    data = MISSIONS[name]()
    sims = [simulate({**data, "sim": {**data["sim"], "seed": seed}}, tmp_path / f"sim-{seed}")
            for seed in SEEDS]
    rehearsed = [rehearse(data, tmp_path / f"rehearsal-{seed}", seed)
                 for seed in CANDIDATE_SEEDS]
    assert_parity(name, median_run(rehearsed), sims)


def test_a_target_while_holding_is_refused_in_the_rehearsal_as_in_sim(tmp_path: Path) -> None:
    data = missions.refusal()
    sim = simulate(data, tmp_path / "sim")
    rehearsed = rehearse(data, tmp_path / "rehearsal")
    reason = "target only with the swarm on, state is hold"

    def refusals(summary: dict[str, Any]) -> list[tuple[Any, ...]]:
        return [(r["step"], r["name"], r["agent"], r["kind"], r["reason"])
                for r in summary["refused"]]

    expected = [(2, "too early", agent, "target", reason) for agent in (1, 2)]
    assert refusals(sim) == expected
    assert refusals(rehearsed) == expected, rehearsed["refused"]
    for r in rehearsed["refused"]:
        assert abs(r["t"] - 4.0) <= STEP_TIME  # the step's fire time, within the station's tick
    assert [s[:2] for s in fired(rehearsed)] == [s[:2] for s in fired(sim)]
    assert rehearsed["outcome"] == "completed"  # a refusal is reported, not a failure
