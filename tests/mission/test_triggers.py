"""Mission step triggers: at / after / until (condition and timeout), in order."""

from __future__ import annotations

import numpy as np

from visswarm_fly.mission.schema import After, At, ReleaseAction, Step, TargetAction, Until
from visswarm_fly.mission.triggers import StepSequencer


def _release(index: int, trigger: At | After | Until) -> Step:
    return Step(index=index, trigger=trigger, action=ReleaseAction(agents=(1,)))


def _target(index: int, trigger: At | After | Until, position: tuple[float, float, float]) -> Step:
    return Step(index=index, trigger=trigger, action=TargetAction(agents=(1,), position=position))


def test_at_fires_at_its_mission_time_not_before() -> None:
    seq = StepSequencer([_release(0, At(2.0))])
    assert seq.due(1.9) == []
    [fired] = seq.due(2.0)
    assert (fired.step.index, fired.time, fired.how) == (0, 2.0, "at")
    assert seq.finished


def test_after_counts_from_the_previous_step() -> None:
    seq = StepSequencer([_release(0, At(5.0)), _release(1, After(3.0))])
    assert [f.how for f in seq.due(5.0)] == ["at"]
    assert seq.due(7.9) == []
    [fired] = seq.due(8.0)
    assert (fired.step.index, fired.how) == (1, "after")


def test_first_after_counts_from_mission_start() -> None:
    seq = StepSequencer([_release(0, After(1.5))])
    assert seq.due(1.4) == []
    assert [f.how for f in seq.due(1.5)] == ["after"]


def test_steps_wait_in_order_and_several_can_fire_at_once() -> None:
    seq = StepSequencer([_release(0, At(3.0)), _release(1, At(1.0)), _release(2, After(0.0))])
    assert seq.due(1.0) == []  # step 1's time has come, but step 0 is still waiting
    assert [(f.step.index, f.how) for f in seq.due(3.0)] == [(0, "at"), (1, "at"), (2, "after")]


def test_until_fires_on_condition_when_every_condition_holds() -> None:
    steps = [
        _target(0, At(0.0), (10.0, 0.0, 0.0)),
        _release(1, Until(com_within=0.5, speed_below=0.5, timeout=100.0)),
    ]
    seq = StepSequencer(steps)
    seq.due(0.0, com=np.zeros(3), swarm_speed=0.0)
    assert seq.due(1.0, com=np.array([9.0, 0.0, 0.0]), swarm_speed=0.1) == []  # too far
    assert seq.due(2.0, com=np.array([9.8, 0.0, 0.0]), swarm_speed=0.9) == []  # too fast
    [fired] = seq.due(3.0, com=np.array([9.8, 0.0, 0.2]), swarm_speed=0.4)
    assert (fired.step.index, fired.time, fired.how) == (1, 3.0, "condition")


def test_until_times_out_after_the_previous_step() -> None:
    steps = [
        _target(0, At(10.0), (10.0, 0.0, 0.0)),
        _release(1, Until(com_within=0.5, timeout=5.0)),
    ]
    seq = StepSequencer(steps)
    far = np.array([100.0, 0.0, 0.0])
    seq.due(10.0, com=far, swarm_speed=0.0)
    assert seq.due(14.9, com=far, swarm_speed=0.0) == []
    [fired] = seq.due(15.0, com=far, swarm_speed=0.0)
    assert fired.how == "timeout"


def test_com_within_needs_a_target_position_first() -> None:
    seq = StepSequencer([_release(0, Until(com_within=1.0, timeout=4.0))])
    assert seq.due(1.0, com=np.zeros(3), swarm_speed=0.0) == []
    assert [f.how for f in seq.due(4.0, com=np.zeros(3), swarm_speed=0.0)] == ["timeout"]


def test_com_within_refers_to_the_last_target_set() -> None:
    steps = [
        _target(0, At(0.0), (10.0, 0.0, 0.0)),
        _target(1, At(0.0), (0.0, 20.0, 0.0)),
        _release(2, Until(com_within=1.0)),
    ]
    seq = StepSequencer(steps)
    assert len(seq.due(0.0, com=np.array([10.0, 0.0, 0.0]), swarm_speed=0.0)) == 2
    assert seq.due(1.0, com=np.array([10.0, 0.0, 0.0]), swarm_speed=0.0) == []
    assert [f.how for f in seq.due(2.0, com=np.array([0.0, 20.5, 0.0]), swarm_speed=0.0)] == [
        "condition"
    ]


def test_no_swarm_means_no_condition_holds() -> None:
    seq = StepSequencer([_release(0, Until(speed_below=1.0, timeout=2.0))])
    assert seq.due(1.0, com=None, swarm_speed=None) == []
    assert [f.how for f in seq.due(2.0)] == ["timeout"]
