"""Who commands the vehicle: the pure value's transitions and the agent's locked holder."""

from __future__ import annotations

import threading

from visswarm_fly.agent.vehicle_authority import VehicleAuthority
from visswarm_fly.decisions.lifecycle import State
from visswarm_fly.decisions.setpoint_authority import (
    SetpointAuthority,
    StreamHolder,
    lifecycle_commands,
)


def test_the_loop_takes_the_stream_commands_and_is_confirmed() -> None:
    a = SetpointAuthority()
    assert a.holder is StreamHolder.NOBODY and not a.loop_may_send and not a.stream_held
    a = a.loop_takes_stream()
    assert a.loop_may_send and a.stream_held and not a.commanding
    a = a.loop_commands().offboard_requested()
    assert a.commanding and not a.offboard_confirmed
    assert a.swarming(State.SWARM) and not a.swarming(State.GOTO)
    a = a.offboard_reported()
    assert a.offboard_confirmed
    a = a.loop_stops()
    assert not a.commanding and not a.offboard_confirmed
    assert a.loop_may_send  # stopping does not release the stream: a release does
    assert a.released().holder is StreamHolder.NOBODY


def test_the_watchdog_takes_over() -> None:
    a = SetpointAuthority().loop_takes_stream().loop_commands()
    assert not a.watchdog_took_over
    braking = a.watchdog_takes_stream()
    assert braking.watchdog_took_over and not braking.loop_may_send and braking.stream_held
    reported = braking.released().watchdog_reports(0.4)
    assert reported.watchdog_took_over and reported.watchdog_stall == 0.4
    assert not reported.trip_handled().watchdog_took_over


def test_the_lifecycle_commands_in_goto_and_swarm_only() -> None:
    assert {s for s in State if lifecycle_commands(s)} == {State.GOTO, State.SWARM}


def test_the_holder_sends_only_the_loops_setpoints_and_counts() -> None:
    authority = VehicleAuthority()
    sent: list[str] = []
    assert not authority.send_for_loop(lambda: sent.append("early"))
    authority.loop_takes_stream()
    assert authority.send_for_loop(lambda: sent.append("loop"))
    brake = threading.Thread(
        target=authority.brake_for_watchdog, args=(lambda: sent.append("brake"),))
    brake.start()
    brake.join()
    assert not authority.send_for_loop(lambda: sent.append("late"))
    assert sent == ["loop", "brake"]
    assert (authority.setpoints_sent, authority.setpoints_refused) == (1, 2)
    assert authority.holder is StreamHolder.WATCHDOG
    authority.watchdog_reports(0.3)
    assert authority.take_trip() == 0.3 and authority.take_trip() is None
