"""The agent's clock: offset to the autopilot's time, its uncertainty, and the swarm-on bound."""

from __future__ import annotations

from visswarm_fly import orders
from visswarm_fly.agent.clock import (
    CLOCK_NONE,
    ClockEstimate,
    ClockOffset,
    SwarmClock,
    clock_blocker,
)
from visswarm_fly.decisions import lifecycle as lc


def test_the_least_delayed_sample_is_the_estimate() -> None:
    offsets = ClockOffset(window=4)
    assert offsets.estimate() == ClockEstimate(None, None, 0)
    # The autopilot is 2.0 s ahead; the samples arrive 10, 30, 5 and 20 ms late.
    for sent, delay in ((100.0, 0.010), (101.0, 0.030), (102.0, 0.005), (103.0, 0.020)):
        offsets.add(sent, sent - 2.0 + delay)
    e = offsets.estimate()
    assert abs(e.offset - 1.995) < 1e-9  # type: ignore[operator]
    assert abs(e.spread - 0.010) < 1e-9  # type: ignore[operator]  # 1.995 − median 1.985
    assert e.samples == 4
    offsets.add(104.0, 102.0 + 0.040)  # the window forgets the 10 ms sample
    assert abs(offsets.estimate().offset - 1.995) < 1e-9  # type: ignore[operator]


def test_autopilot_clock_adds_the_offset_to_the_host_clock() -> None:
    host = [1000.0]
    clock = SwarmClock("autopilot", host=lambda: host[0])
    assert clock.now() == 1000.0  # nothing from the autopilot yet
    clock.on_autopilot_time(0)  # PX4 without a time: ignored
    assert clock.estimate().samples == 0
    clock.on_autopilot_time(1_002_500_000)  # 1002.5 s
    host[0] = 1001.0
    assert clock.now() == 1003.5
    assert SwarmClock("host", host=lambda: host[0]).now() == 1001.0


def test_autopilot_clock_refuses_without_time_or_when_uncertain() -> None:
    assert clock_blocker("autopilot", ClockEstimate(None, None, 0), 0.25) == CLOCK_NONE
    assert clock_blocker("autopilot", ClockEstimate(3.0, 0.05, 5), 0.25) == ""  # offset is fine
    reason = clock_blocker("autopilot", ClockEstimate(3.0, 0.3, 5), 0.25)
    assert reason == "clock offset uncertain: ±0.300 s > flight.max_clock_offset 0.25 s"


def test_host_clock_is_trusted_unless_the_autopilot_disagrees() -> None:
    assert clock_blocker("host", ClockEstimate(None, None, 0), 0.25) == ""
    assert clock_blocker("host", ClockEstimate(-0.1, 0.0, 3), 0.25) == ""
    reason = clock_blocker("host", ClockEstimate(-0.4, 0.0, 3), 0.25)
    assert reason == "host clock -0.400 s off the autopilot's time > flight.max_clock_offset 0.25 s"


def test_swarm_on_is_refused_with_the_reason_and_nothing_changes() -> None:
    life = lc.Lifecycle(lc.State.HOLD)
    decision = life.request(lc.Request(orders.Swarm(True), unsafe=CLOCK_NONE))
    assert not decision.accepted and decision.reason == CLOCK_NONE and not decision.effects
    assert life.state is lc.State.HOLD
    assert life.request(lc.Request(orders.Swarm(True))).accepted
    assert life.state is lc.State.SWARM
    # Already swarming: an unsafe clock does not take it out (that is not a request's job).
    assert life.request(lc.Request(orders.Swarm(True), unsafe=CLOCK_NONE)).accepted
