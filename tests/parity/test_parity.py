"""What you simulate is what you fly: each parity mission flown on the SITL stub (onboard
agents and ground station, real processes) and simulated with the stub's vehicle settings.

Asserted per mission (issue 10): the same steps fire in the same order, each within 2 s;
min d_min and mean d_avgmin within 10 %; the final centre of mass within 1.5 m; no refusal
in either. And one lifecycle rule flown (the refusal mission): a target while the swarm is
off is refused in flight with the same reason, step and agents as in the simulator.

The flights run one after the other by default (VISSWARM_PARITY_FLIGHTS=2 flies two side
by side, each on its own ports): about 7 minutes of wall time for the module. Two or four
at once overloaded a busy 2-core machine (MAVSDK's offboard and land calls timed out).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from tests.ground.flight_logs import assert_no_traceback
from tests.parity import missions
from tests.parity.flights import fly_all, simulate

pytestmark = [pytest.mark.integration, pytest.mark.slow]

MISSIONS: dict[str, Callable[[], dict[str, Any]]] = {
    "demo": missions.demo,
    "no-goal": missions.no_goal,
    "leaders-followers": missions.leaders_followers,
    "refusal": missions.refusal,
}
FLIGHTS_TIMEOUT = 900.0  # s for every flight to end (generous: a loaded 2-core machine)
STEP_TIME = 2.0  # s
METRIC_SHARE = 0.10
FINAL_COM = 1.5  # m

Runs = dict[str, tuple[dict[str, Any], dict[str, Any]]]  # name -> (sim summary, flight summary)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Runs]:
    root = tmp_path_factory.mktemp("parity")
    # The simulations first: they also compile the core's kernels into the on-disk cache
    # before any agent swarms (a cold cache stalls an agent's first swarm tick).
    sims = {name: simulate(make(), root / "sim" / name) for name, make in MISSIONS.items()}
    parallel = int(os.environ.get("VISSWARM_PARITY_FLIGHTS", "1"))
    missions_data = {name: make() for name, make in MISSIONS.items()}
    flights = fly_all(missions_data, root / "flight", parallel, FLIGHTS_TIMEOUT)
    yield {name: (sims[name], flights[name].summary()) for name in MISSIONS}
    for flight in flights.values():
        assert_no_traceback(flight.out)


def _fired(summary: dict[str, Any]) -> list[tuple[int, str, float]]:
    return [(s["index"], s.get("name", ""), s["time"]) for s in summary["steps_fired"]]


def _close(a: float, b: float, share: float) -> bool:
    return abs(a - b) <= share * max(abs(a), abs(b))


def _report(name: str, sim: dict[str, Any], flight: dict[str, Any]) -> str:
    return (
        f"{name}: sim steps {_fired(sim)} flight steps {_fired(flight)}; min d_min "
        f"{sim['min_dmin']} / {flight['min_dmin']}; mean d_avgmin {sim['mean_davgmin']} / "
        f"{flight['mean_davgmin']}; final COM {sim['final_com']} / {flight['final_com']}; "
        f"flight outcome {flight['outcome']}, agent errors {flight.get('agent_errors')}"
    )


PARITY = ["demo", "no-goal", "leaders-followers"]
CHECKS = ["steps", "step times", "distances", "final com"]


def _cases() -> list[Any]:
    return [
        pytest.param(name, check, id=f"{name}-{check}") for name in PARITY for check in CHECKS
    ]


@pytest.mark.timeout(1200)
@pytest.mark.parametrize(("name", "check"), _cases())
def test_the_flight_flies_what_the_simulator_simulated(runs: Runs, name: str, check: str) -> None:
    sim, flight = runs[name]
    report = _report(name, sim, flight)
    assert sim["agents"] <= 5 and sim["sim_time"] <= 100.0  # CI's budget (issue 10)
    assert flight["outcome"] == "completed", report
    assert sim["refused"] == [] and flight["refused"] == [], report
    sim_steps, flight_steps = _fired(sim), _fired(flight)
    if check == "steps":  # the same steps in the same order
        assert [s[:2] for s in flight_steps] == [s[:2] for s in sim_steps], report
    elif check == "step times":
        assert [s[:2] for s in flight_steps] == [s[:2] for s in sim_steps], report
        for (index, _, t_sim), (_, _, t_flight) in zip(sim_steps, flight_steps, strict=True):
            assert abs(t_flight - t_sim) <= STEP_TIME, f"step {index}: {report}"
    elif check == "distances":
        assert _close(flight["min_dmin"], sim["min_dmin"], METRIC_SHARE), report
        assert _close(flight["mean_davgmin"], sim["mean_davgmin"], METRIC_SHARE), report
    else:
        assert math.dist(flight["final_com"], sim["final_com"]) <= FINAL_COM, report


@pytest.mark.timeout(1200)
def test_a_target_while_holding_is_refused_in_flight_as_in_sim(runs: Runs) -> None:
    sim, flight = runs["refusal"]
    reason = "target only with the swarm on, state is hold"

    def refusals(summary: dict[str, Any]) -> list[tuple[Any, ...]]:
        return [(r["step"], r["name"], r["agent"], r["kind"], r["reason"])
                for r in summary["refused"]]  # fmt: skip

    expected = [(1, "too early", agent, "target", reason) for agent in (1, 2)]
    assert refusals(sim) == expected
    assert refusals(flight) == expected, flight["refused"]
    for r in flight["refused"]:
        assert abs(r["t"] - 4.0) <= STEP_TIME  # the step's fire time, within the station's tick
    assert [s[:2] for s in _fired(flight)] == [s[:2] for s in _fired(sim)]
    assert flight["outcome"] == "completed"  # a refusal is reported, not a failure
