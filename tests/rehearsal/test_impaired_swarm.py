"""Impaired links, the whole swarm, rehearsed: four agents fly a shared goal with EVERY link
between the nodes (agents and ground station, both ways) impaired from the swarm on to the
end, three rehearsals:

    clean       nothing added
    impaired    250 ms ± 50 ms and 10 % "loss", latency compensation to second order
                (`extrapolate: acceleration`; the clean rehearsal too)
    raw         the same impairment, `observation.fadar.compensate: false`

Loss as over Zenoh's TCP link: nothing is lost, a lost segment arrives 0.2 s late (about
Linux's minimum retransmission timeout) and everything behind it waits (in order: head-of-
line blocking; `LinkModel.stall`).

Oscillation while the swarm should hold (from the step "arrived", when its centre is at the
goal, to the `land` step 25 s later), from a silent observer's undelayed view of the poses:
the RMS of the agents' horizontal speeds (m/s) and the spread (standard deviation, m) of
d_avgmin (each agent's nearest-neighbour distance, averaged over the swarm, in 0.25 s bins).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tests.rehearsal.flight import HOLD_STEP, SPACING, RehearsedFlight, fault_mission
from visswarm_fly.rehearsal.bus import LinkModel
from visswarm_fly.rehearsal.operator import Action
from visswarm_fly.rehearsal.runner import Rehearsal

pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[2]
AGENTS = 4
HOLD = 25.0  # s, from "arrived" to "land"
IMPAIRED = LinkModel(delay=0.25, jitter=0.05, loss=0.1, stall=0.2)
# The bound: compensated, the oscillation at most 1.5x the clean swarm's; uncompensated,
# measurably worse than compensated.
RMS_RATIO, SPREAD_RATIO = 1.5, 1.5
SPREAD_FLOOR = 0.1  # m: below it a spread is the measurement's resolution


def shared_goal_mission(name: str, compensate: bool) -> dict[str, Any]:
    goal = [SPACING * (AGENTS - 1) / 2, 12.0, 5.0]
    mission = fault_mission(AGENTS, name)
    mission["observation"] = {"fadar": {"compensate": compensate, "extrapolate": "acceleration"}}
    mission["steps"] = [
        HOLD_STEP,
        {"at": 8.0, "name": "shared goal", "target": {"agents": "all", "position": goal}},
        # the same goal again: a marker of when the swarm is there (the hold starts)
        {"until": {"com_within": 1.5, "speed_below": 0.5, "timeout": 30.0},
         "name": "arrived", "target": {"agents": "all", "position": goal}},
        {"after": HOLD, "name": "land", "land": {"agents": "all"}},
    ]
    return mission


def _fly(tmp_path: Path, name: str, impaired: bool, compensate: bool) -> dict[str, float]:
    holder: list[RehearsedFlight] = []

    async def impair(rehearsal: Rehearsal) -> None:
        nodes = (*(f"agent-{k}" for k in rehearsal.agents), "ground")
        holder[0].impair(nodes, IMPAIRED)

    actions = (Action(0.0, impair, "impair every link"),) if impaired else ()
    flight = RehearsedFlight(tmp_path / name, shared_goal_mission(name, compensate),
                             actions=actions)
    holder.append(flight)
    summary = flight.run()
    assert summary["outcome"] == "completed", summary["outcome"]
    assert [s["name"] for s in summary["steps_fired"]] == ["hold", "shared goal", "arrived", "land"]
    assert summary["refused"] == [] and summary["never_acknowledged"] == [], summary
    flight.assert_safe()
    if impaired:
        assert flight.rehearsal.bus.stalled > 100  # the loss really happened
    fired = {s["name"]: s["time"] for s in summary["steps_fired"]}
    return _hold_figures(flight, flight.t0 + fired["arrived"], flight.t0 + fired["land"])


def _hold_figures(flight: RehearsedFlight, t0: float, t1: float) -> dict[str, float]:
    poses = sorted((p for p in flight.observer.poses if t0 - 0.5 <= p[0] <= t1),
                   key=lambda p: p[0])
    speeds = [speed for t, _, _, speed in poses if t >= t0]
    latest: dict[int, tuple[float, np.ndarray]] = {}
    davgmin: list[float] = []
    edge, i = t0, 0
    while edge <= t1:
        while i < len(poses) and poses[i][0] <= edge:
            t, agent, enu, _ = poses[i]
            latest[agent] = (t, enu)
            i += 1
        fresh = [p for t, p in latest.values() if edge - t <= 0.5]
        if len(fresh) == AGENTS:
            points = np.array(fresh)
            d = np.linalg.norm(points[:, None] - points[None, :], axis=2)
            np.fill_diagonal(d, np.inf)
            davgmin.append(float(d.min(axis=1).mean()))
        edge += 0.25
    assert len(speeds) > 100 and len(davgmin) > 20, (len(speeds), len(davgmin))
    return {"rms": math.sqrt(float(np.mean(np.square(speeds)))),
            "spread": float(np.std(davgmin))}


@pytest.fixture(scope="module")
def figures(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, float]]:
    root = tmp_path_factory.mktemp("impaired-swarm")
    return {
        "clean": _fly(root, "clean", impaired=False, compensate=True),
        "impaired": _fly(root, "impaired", impaired=True, compensate=True),
        "raw": _fly(root, "raw", impaired=True, compensate=False),
    }


def test_250_ms_and_loss_hold_within_bounds_of_clean_with_compensation(
    figures: dict[str, dict[str, float]],
) -> None:
    clean, impaired = figures["clean"], figures["impaired"]
    assert impaired["rms"] <= RMS_RATIO * clean["rms"], figures
    assert impaired["spread"] <= SPREAD_RATIO * max(clean["spread"], SPREAD_FLOOR), figures


def test_without_compensation_the_same_link_holds_measurably_worse(
    figures: dict[str, dict[str, float]],
) -> None:
    impaired, raw = figures["impaired"], figures["raw"]
    assert raw["rms"] > 1.2 * impaired["rms"], figures
    assert raw["spread"] > 1.5 * impaired["spread"], figures


def test_the_hold_delay_bench_flies_this_mission() -> None:
    """bench/bench_hold_delay.py flies bench/impaired_swarm.yaml: it must be this mission."""
    bench = yaml.safe_load((REPO / "bench" / "impaired_swarm.yaml").read_text(encoding="utf-8"))
    ours = shared_goal_mission("impaired-swarm", compensate=True)
    del bench["name"], ours["name"], ours["observation"]  # the bench sets them per case
    assert bench == ours
