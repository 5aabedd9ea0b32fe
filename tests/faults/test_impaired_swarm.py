"""Impaired links, the whole swarm: four agents fly a shared goal with EVERY Zenoh link
(agents and ground station, both ways) through one `TcpRelay`, three flights side by side:

    clean       the relay adds nothing (the same path, so the comparison is fair)
    impaired    250 ms ± 50 ms per chunk and 10 % "loss", latency compensation to second
                order (`extrapolate: acceleration`; the clean flight too)
    raw         the same impairment, `observation.fadar.compensate: false`

Loss over TCP: Zenoh's TCP link never loses a frame; a lost segment shows as a stall while
the sender retransmits. The relay models that: a chunk read is "lost" with probability 0.1
and then waits 0.2 s more (about Linux's minimum retransmission timeout), and since TCP
keeps order, everything behind it waits too (head-of-line blocking). The impairment starts
once the swarm is on and lasts to the end.

Oscillation while the swarm should hold (from the step "arrived", when its centre is at the
goal, to the `land` step 15 s later), from a silent observer's undelayed view of the poses:
the RMS of the agents' horizontal speeds (m/s) and the spread (standard deviation, m) of
d_avgmin (each agent's nearest-neighbour distance, averaged over the swarm, in 0.25 s bins).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.faults.flight import HOLD_STEP, SPACING, FaultFlight, FlightPlan, fault_mission
from tests.faults.runner import FaultCase, FaultResult, FlightPool
from tests.machine import POSE_AGE_P99, machine_starved

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]

AGENTS = 4
HOLD = 25.0  # s, from "arrived" to "land" (15 s measured the clean flight too noisily)
DELAY, JITTER, LOSS, STALL = 0.25, 0.05, 0.1, 0.2  # s, s, probability, s


def shared_goal_mission(name: str, compensate: bool) -> dict[str, Any]:
    goal = [SPACING * (AGENTS - 1) / 2, 12.0, 5.0]
    mission = fault_mission(AGENTS, name)
    # Second order (+ ½ estimated acceleration × age²) when compensated: what meets the bound
    mission["observation"] = {"fadar": {"compensate": compensate, "extrapolate": "acceleration"}}
    mission["steps"] = [
        HOLD_STEP,
        {"at": 8.0, "name": "shared goal", "target": {"agents": "all", "position": goal}},
        # the same goal again: a marker of when the swarm is there (the hold starts)
        {"until": {"com_within": 1.5, "speed_below": 0.5, "timeout": 30.0},
         "name": "arrived", "target": {"agents": "all", "position": goal}},
        {"after": HOLD, "name": "land", "land": {"agents": "all"}},
    ]  # fmt: skip
    return mission


def _hold_figures(flight: FaultFlight, t0: float, t1: float) -> dict[str, float]:
    """RMS speed (m/s) and d_avgmin spread (m) between monotonic t0 and t1 (observer's view)."""
    assert flight.observer is not None
    with flight.observer.lock:
        speeds = [s for t, _, s in flight.observer.speeds if t0 <= t <= t1]
        poses = [p for p in flight.observer.poses if t0 - 0.5 <= p[0] <= t1]
    latest: dict[int, tuple[float, np.ndarray]] = {}
    davgmin: list[float] = []
    edge, i = t0, 0
    poses.sort()
    while edge <= t1:
        while i < len(poses) and poses[i][0] <= edge:
            t, agent, e, n, u = poses[i]
            latest[agent] = (t, np.array([e, n, u]))
            i += 1
        fresh = [p for t, p in latest.values() if edge - t <= 0.5]
        if len(fresh) == AGENTS:
            points = np.array(fresh)
            d = np.linalg.norm(points[:, None] - points[None, :], axis=2)
            np.fill_diagonal(d, np.inf)
            davgmin.append(float(d.min(axis=1).mean()))
        edge += 0.25
    return {
        "rms_speed": math.sqrt(float(np.mean(np.square(speeds)))) if speeds else math.nan,
        "davgmin_spread": float(np.std(davgmin)) if davgmin else math.nan,
        "speed_samples": float(len(speeds)),
        "davgmin_samples": float(len(davgmin)),
    }


def _fly_and_measure(impaired: bool) -> Any:
    def inject(flight: FaultFlight, swarm_on: float) -> dict[str, Any]:
        assert flight.zenoh_relay is not None
        if impaired:
            flight.zenoh_relay.impair(delay=DELAY, jitter=JITTER, loss=LOSS, stall=STALL)
        flight.wait_ground("step 2 (", 150.0)  # "arrived" (after "hold" and "shared goal")
        t0 = time.monotonic()
        flight.wait_ground("step 3 (", HOLD + 30.0)  # "land"
        t1 = time.monotonic()
        flight.wait_ground("landing: done", 120.0)
        seen = {**_hold_figures(flight, t0, t1), "stalled": flight.zenoh_relay.stats.stalled}
        (flight.root / "hold.json").write_text(json.dumps(seen), encoding="utf-8")  # to report
        return seen

    return inject


def _starved(impaired: bool) -> Callable[[Path], str]:
    """A flight the machine paused, or whose loop it stalled, flies again: its figures are
    the machine's (one loaded run measured the uncompensated flight only 1.09x worse, six
    others 1.6-2.8x). The clean flight's poses must also be as fresh as a quiet machine's
    (the impaired flights' are 0.3-0.5 s old by design)."""
    return lambda out: machine_starved(out, None if impaired else POSE_AGE_P99)


def _case(name: str, impaired: bool, compensate: bool) -> FaultCase:
    plan = FlightPlan(name, agents=AGENTS, relay_all=True,
                      mission=shared_goal_mission(name, compensate))  # fmt: skip
    return FaultCase(plan, _fly_and_measure(impaired), starved=_starved(impaired))


CLEAN = _case("swarm-clean", impaired=False, compensate=True)
IMPAIRED = _case("swarm-250ms-loss-compensated", impaired=True, compensate=True)
RAW = _case("swarm-250ms-loss-raw", impaired=True, compensate=False)


def _completed_and_safe(result: FaultResult) -> None:
    summary = result.report.summary
    assert summary is not None and summary["outcome"] == "completed", summary
    assert [s["name"] for s in summary["steps_fired"]] == ["hold", "shared goal", "arrived", "land"]
    assert summary["refused"] == [] and summary["never_acknowledged"] == [], summary
    result.report.assert_safe()  # no pair below 3 m, every exit 0, all down and disarmed
    assert result.report.closest_pair > 3.0


def _figures(result: FaultResult) -> tuple[float, float]:
    seen = result.seen
    assert seen["speed_samples"] > 100 and seen["davgmin_samples"] > 20, seen
    return seen["rms_speed"], seen["davgmin_spread"]


# Issue 11's bound: compensated, the oscillation at most 1.5x the clean flight's. Measured
# with second-order compensation (`extrapolate: acceleration`): RMS speed
# 0.81-1.22x and d_avgmin spread 0.64-1.09x of the clean flight's (four flights on
# 2026-12-23, two busy loops, the spread against the floor below); the
# simulator's model of this flight (bench/bench_hold_delay.py, 5 seeds) 0.92x / 0.77x.
# First order only measured 1.17-1.84x and 1.28-2.99x in seven runs (docs/performance.md,
# "Impaired links, flown"). The clean flight's own spread varies 0.07-0.15 m between runs:
# below SPREAD_FLOOR it is the measurement's noise, so the spread is compared with at least
# that.
RMS_RATIO, SPREAD_RATIO = 1.5, 1.5
SPREAD_FLOOR = 0.1  # m


@pytest.mark.fault_case(CLEAN)
@pytest.mark.fault_case(IMPAIRED)
def test_250_ms_and_loss_fly_safely_and_hold_within_bounds_of_clean_with_compensation(
    fault_flights: FlightPool,
) -> None:
    clean, impaired = fault_flights.result(CLEAN), fault_flights.result(IMPAIRED)
    _completed_and_safe(clean)
    _completed_and_safe(impaired)
    assert impaired.seen["stalled"] > 10, impaired.seen  # the loss really happened
    (rms_clean, spread_clean), (rms, spread) = _figures(clean), _figures(impaired)
    print(f"clean: rms {rms_clean:.3f} m/s spread {spread_clean:.3f} m; "
          f"impaired, compensated: rms {rms:.3f} m/s spread {spread:.3f} m")
    assert rms <= RMS_RATIO * rms_clean, (rms, rms_clean)
    assert spread <= SPREAD_RATIO * max(spread_clean, SPREAD_FLOOR), (spread, spread_clean)


@pytest.mark.fault_case(IMPAIRED)
@pytest.mark.fault_case(RAW)
def test_without_compensation_the_same_link_holds_measurably_worse(
    fault_flights: FlightPool,
) -> None:
    impaired, raw = fault_flights.result(IMPAIRED), fault_flights.result(RAW)
    _completed_and_safe(raw)
    (rms, spread), (rms_raw, spread_raw) = _figures(impaired), _figures(raw)
    print(f"impaired, compensated: rms {rms:.3f} spread {spread:.3f}; "
          f"raw: rms {rms_raw:.3f} spread {spread_raw:.3f}")
    # Measured 1.6-1.9x (RMS) and 2.2-3.2x (spread) worse than first-order compensation,
    # 2.75x and 6.2x worse than second order (docs/performance.md).
    assert rms_raw > 1.2 * rms and spread_raw > 1.5 * spread, (rms, spread, rms_raw, spread_raw)
