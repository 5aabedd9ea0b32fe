"""Synchronised commands on the agent: a command with `at` waits for it; late ones are counted."""

from __future__ import annotations

from visswarm_fly.agent.command_schedule import CommandSchedule
from visswarm_fly.fadar.messages import Command
from visswarm_fly.orders import Heartbeat, order_of


def cmd(seq: int, kind: str = "release", at: float | None = None) -> Command:
    return Command(seq=seq, stamp=100.0, sender="ground", target="all", order=order_of(kind),
                   at=at)


def test_a_command_without_a_time_goes_at_once() -> None:
    schedule = CommandSchedule()
    assert schedule.ready([cmd(1, "heartbeat"), cmd(2)], now=100.0) == [cmd(1, "heartbeat"), cmd(2)]
    assert schedule.late == 0 and len(schedule) == 0


def test_a_timed_command_waits_for_its_time() -> None:
    schedule = CommandSchedule()
    target = cmd(3, at=100.5)
    assert schedule.ready([target], now=100.01) == []
    assert len(schedule) == 1
    assert schedule.ready([], now=100.49) == []
    assert schedule.ready([], now=100.5) == [target]  # on its time: not late
    assert schedule.ready([], now=101.0) == [] and schedule.late == 0


def test_a_command_past_its_time_goes_at_once_and_counts_late() -> None:
    schedule = CommandSchedule()
    assert schedule.ready([cmd(4, at=99.0)], now=101.0) == [cmd(4, at=99.0)]
    assert schedule.late == 1


def test_due_commands_go_by_time_then_arrival_before_the_new_ones() -> None:
    schedule = CommandSchedule()
    a, b, c = cmd(5, at=100.8), cmd(6, at=100.6), cmd(7, at=100.6)
    assert schedule.ready([a, b, c], now=100.0) == []
    hold = cmd(8, "hold")
    assert schedule.ready([hold], now=100.7) == [b, c, hold]
    assert schedule.ready([], now=100.8) == [a]


def test_every_arrival_notes_its_delay_for_the_ground_stations_lead() -> None:
    schedule = CommandSchedule()
    assert schedule.delay is None
    beat = Command(seq=1, stamp=99.9, sender="ground", target="all", order=Heartbeat())
    schedule.ready([beat, cmd(2, at=100.5)], now=100.2)  # stamps 99.9 and 100.0
    assert abs(schedule.delay - 0.3) < 1e-9  # type: ignore[operator]
    for k in range(25):  # only the last 20 count
        schedule.ready([Command(seq=3 + k, stamp=200.0, sender="g", target=1, order=Heartbeat())],
                       now=200.05)
    assert abs(schedule.delay - 0.05) < 1e-9  # type: ignore[operator]
