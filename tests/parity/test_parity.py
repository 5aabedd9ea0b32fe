"""What you simulate is what you fly: each parity mission flown on the SITL stub (onboard
agents and ground station, real processes) and simulated with the stub's vehicle settings.

Asserted per mission (issue 10): the same steps fire in the same order, each within 2 s;
min d_min and mean d_avgmin within 10 %; the final centre of mass within 1.5 m; no refusal
in either. And one lifecycle rule flown (the refusal mission): a target while the swarm is
off is refused in flight with the same reason, step and agents as in the simulator.

"The simulator" is the mission simulated with SIM_SEEDS seeds: the seed draws what the
flight's network draws (each agent's pose phase, the poses' jitter), and one seed's
figure is one sample of the simulator's answer (the leaders-followers mission's min d_min
is 5.44-5.94 m over three seeds). The bounds hold against that spread: a flight's figure
within 10 % of the range of the seeds' (a step within 2 s of it; the final centre of mass
within 1.5 m of one seed's).

A flight the machine failed, paused or starved flies once more (tests/parity/flights.py:
`machine_failure`, and `machine_paused`, `machine_slow` of tests/machine.py; the reason is printed).

The flights run two side by side by default, each on its own ports (CI's time budget;
VISSWARM_PARITY_FLIGHTS=1 flies them one after the other, about 6 minutes of wall time for
the module). Four at once overloaded a busy 2-core machine (MAVSDK's offboard and land
calls timed out).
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

# In this order two at a time: the short refusal flight beside the demo, then the
# leaders-followers and the no-goal flights (at most 9 agents at once).
MISSIONS: dict[str, Callable[[], dict[str, Any]]] = {
    "demo": missions.demo,
    "refusal": missions.refusal,
    "leaders-followers": missions.leaders_followers,
    "no-goal": missions.no_goal,
}
FLIGHTS_TIMEOUT = 900.0  # s for every flight to end (generous: a loaded 2-core machine)
STEP_TIME = 2.0  # s
METRIC_SHARE = 0.10
FINAL_COM = 1.5  # m
SIM_SEEDS = (0, 1, 2, 3, 4)

# name -> (the sim's summaries, one per seed; the flight's summary)
Runs = dict[str, tuple[list[dict[str, Any]], dict[str, Any]]]


def _seeded(data: dict[str, Any], seed: int) -> dict[str, Any]:
    return {**data, "sim": {**data["sim"], "seed": seed}}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Runs]:
    root = tmp_path_factory.mktemp("parity")
    # The simulations first: they also compile the core's kernels into the on-disk cache
    # before any agent swarms (a cold cache stalls an agent's first swarm tick).
    sims = {
        name: [simulate(_seeded(make(), seed), root / "sim" / f"{name}-{seed}")
               for seed in SIM_SEEDS]
        for name, make in MISSIONS.items()
    }  # fmt: skip
    parallel = int(os.environ.get("VISSWARM_PARITY_FLIGHTS", "2"))
    missions_data = {name: make() for name, make in MISSIONS.items()}
    flights = fly_all(missions_data, root / "flight", parallel, FLIGHTS_TIMEOUT)
    yield {name: (sims[name], flights[name].summary()) for name in MISSIONS}
    for flight in flights.values():
        assert_no_traceback(flight.out)


def _fired(summary: dict[str, Any]) -> list[tuple[int, str, float]]:
    return [(s["index"], s.get("name", ""), s["time"]) for s in summary["steps_fired"]]


def _within(value: float, sims: list[float], share: float) -> bool:
    """`value` within `share` of the range of the simulator's seeds."""
    return (1.0 - share) * min(sims) <= value <= (1.0 + share) * max(sims)


def _report(name: str, sims: list[dict[str, Any]], flight: dict[str, Any]) -> str:
    def each(key: str) -> list[Any]:
        return [sim[key] for sim in sims]

    return (
        f"{name}: flight steps {_fired(flight)}, sim steps (seed {SIM_SEEDS[0]}) "
        f"{_fired(sims[0])}, the seeds' last step at {[_fired(s)[-1][2] for s in sims]}; "
        f"min d_min {flight['min_dmin']} / seeds {each('min_dmin')}; mean d_avgmin "
        f"{flight['mean_davgmin']} / seeds {each('mean_davgmin')}; final COM "
        f"{flight['final_com']} / seeds {each('final_com')}; flight outcome "
        f"{flight['outcome']}, agent errors {flight.get('agent_errors')}"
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
    sims, flight = runs[name]
    report = _report(name, sims, flight)
    for sim in sims:
        assert sim["agents"] <= 5 and sim["sim_time"] <= 100.0  # CI's budget (issue 10)
        assert sim["refused"] == [], report
    assert flight["outcome"] == "completed", report
    assert flight["refused"] == [], report
    flight_steps = _fired(flight)
    order = [s[:2] for s in flight_steps]
    if check == "steps":  # the same steps in the same order
        for sim in sims:
            assert [s[:2] for s in _fired(sim)] == order, report
    elif check == "step times":
        for k, (index, _, t_flight) in enumerate(flight_steps):
            times = [_fired(sim)[k][2] for sim in sims]
            low, high = min(times) - STEP_TIME, max(times) + STEP_TIME
            assert low <= t_flight <= high, f"step {index}: {report}"
    elif check == "distances":
        for key in ("min_dmin", "mean_davgmin"):
            assert _within(flight[key], [sim[key] for sim in sims], METRIC_SHARE), report
    else:
        nearest = min(math.dist(flight["final_com"], sim["final_com"]) for sim in sims)
        assert nearest <= FINAL_COM, report


@pytest.mark.timeout(1200)
def test_a_target_while_holding_is_refused_in_flight_as_in_sim(runs: Runs) -> None:
    sim, flight = runs["refusal"][0][0], runs["refusal"][1]
    reason = "target only with the swarm on, state is hold"

    def refusals(summary: dict[str, Any]) -> list[tuple[Any, ...]]:
        return [(r["step"], r["name"], r["agent"], r["kind"], r["reason"])
                for r in summary["refused"]]  # fmt: skip

    expected = [(2, "too early", agent, "target", reason) for agent in (1, 2)]
    assert refusals(sim) == expected
    assert refusals(flight) == expected, flight["refused"]
    for r in flight["refused"]:
        assert abs(r["t"] - 4.0) <= STEP_TIME  # the step's fire time, within the station's tick
    assert [s[:2] for s in _fired(flight)] == [s[:2] for s in _fired(sim)]
    assert flight["outcome"] == "completed"  # a refusal is reported, not a failure
