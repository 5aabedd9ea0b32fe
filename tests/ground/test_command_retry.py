"""Synchronised step commands on the ground: execution time, retries, agents that never answer."""

from __future__ import annotations

from visswarm_fly.ground.command_retry import CommandRetry, Resend, execution_time
from visswarm_fly.orders import Release, Speed, Target

TARGET = Target((1.0, 2.0, 3.0))
AT = 1000.5  # unix s, the target's execution time


def test_the_execution_time_is_now_plus_the_lead() -> None:
    assert execution_time(1000.0) == 1000.5
    assert execution_time(1000.0, lead=2.0) == 1002.0


def test_answered_commands_are_not_sent_again() -> None:
    retry = CommandRetry(retry_after=1.5, tries=3)
    retry.sent(TARGET, AT, seq=10, agents={1, 2, 3}, now=0.0)
    retry.acked(1, 10)
    retry.acked(2, 12)  # a later command answered: agents handle commands in order
    retry.acked(3, 9)  # an older one: not this
    assert retry.waiting == {3: 1}
    assert retry.due(1.4) == []
    assert retry.due(1.5) == [Resend(3, TARGET, AT)]
    retry.acked(3, 31)  # the retry's (new) sequence number
    assert retry.waiting == {} and retry.due(10.0) == [] and retry.never_acknowledged == []
    assert retry.retries == 1


def test_an_agent_that_never_answers_is_given_up_and_reported() -> None:
    retry = CommandRetry(retry_after=1.0, tries=3)
    retry.sent(Release(), 5.5, seq=20, agents={4}, now=5.0)
    sends = [len(retry.due(t)) for t in (5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 9.0)]
    assert sends == [0, 1, 0, 1, 0, 0, 0]  # two retries after the first send, 1 s apart
    assert retry.never_acknowledged == [{"agent": 4, "kind": "release", "seq": 20}]
    assert retry.waiting == {}


def test_an_empty_send_is_not_followed() -> None:
    retry = CommandRetry()
    retry.sent(Speed(on=True), 0.5, seq=1, agents=set(), now=0.0)
    assert retry.waiting == {} and retry.due(100.0) == []


def test_the_lead_grows_with_the_slowest_agents_command_delay() -> None:
    from visswarm_fly.ground.command_retry import MAX_LEAD, command_lead

    assert command_lead([]) == 0.5
    assert command_lead([0.01, 0.05]) == 0.5  # a working link: the default
    assert abs(command_lead([0.02, 2.0]) - 4.1) < 1e-9  # one agent 2 s late: 2 × 2 + 0.1
    assert command_lead([30.0]) == MAX_LEAD
    assert command_lead([0.1], default=1.0) == 1.0


def test_a_slow_agent_is_waited_for_twice_its_command_delay_before_a_retry() -> None:
    retry = CommandRetry(retry_after=1.5, tries=3)
    retry.sent(TARGET, AT, seq=10, agents={1, 3}, now=0.0)
    delays = {1: 0.02, 3: 2.0}  # agent 3's commands (and so its answers) take 2 s
    assert retry.due(1.6, delays) == [Resend(1, TARGET, AT)]  # 1.5 + 0.04 s
    retry.acked(1, 11)
    assert retry.due(5.4, delays) == []  # agent 3: 1.5 + 2 × 2.0 s
    assert retry.due(5.5, delays) == [Resend(3, TARGET, AT)]
    retry.acked(3, 12)
    assert retry.due(100.0, {3: 1000.0}) == [] and retry.retries == 2
