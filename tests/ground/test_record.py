"""The flight record (pure): commands from everyone, acknowledgements, failsafes, outcome."""

from __future__ import annotations

from typing import Any, Literal

from visswarm_fly.fadar.messages import Ack, Command, Status
from visswarm_fly.ground.record import FlightRecord, exit_status, outcome
from visswarm_fly.orders import order_of


def _command(kind: str, seq: int, sender: str = "ground", target: int | Literal["all"] = "all",
             **fields: Any) -> Command:
    return Command(seq=seq, stamp=100.0 + seq, sender=sender, target=target,
                   order=order_of(kind, **fields))


def _status(agent: int, state: str, ack: Ack | None = None, error: str = "") -> Status:
    return Status(id=agent, seq=1, stamp=200.0, state=state, ack=ack, last_error=error)


def test_commands_from_everyone_with_acks_in_order() -> None:
    record = FlightRecord()
    assert record.command(_command("heartbeat", 1), True, None, "waiting") is None
    mission = _command("mission", 2, mission_yaml="name: m\n", mission_hash="ab")
    assert record.command(mission, True, None, "waiting") is not None
    assert record.command(_command("mission", 3, mission_yaml="name: m\n", mission_hash="ab"),
                          True, None, "waiting") is None  # the same hand-out again
    record.command(_command("target", 4, position=(1.0, 2.0, 3.0)), True, 5.0, "mission")
    land = record.command(_command("land", 7, sender="cli"), False, 9.5, "mission")
    assert land is not None
    lines = record.status(_status(1, "landing", Ack(7, True, "", "land")), 9.8, "mission")
    assert lines == ["agent 1: land from cli accepted"]
    assert record.status(_status(1, "landing", Ack(7, True, "", "land")), 9.9, "mission") == []
    refused = Ack(7, False, "land only in the air, state is idle", "land")
    assert record.status(_status(2, "idle", refused), 9.9, "mission") == [
        "agent 2: land from cli refused: land only in the air, state is idle"
    ]
    entries = record.as_json()
    assert [(e["kind"], e["sender"], e["own"]) for e in entries] == [
        ("mission", "ground", True), ("target", "ground", True), ("land", "cli", False)
    ]
    assert entries[1]["fields"] == {"position": [1.0, 2.0, 3.0]} and entries[1]["t"] == 5.0
    assert entries[2]["acks"] == {
        "1": {"accepted": True, "reason": ""},
        "2": {"accepted": False, "reason": "land only in the air, state is idle"},
    }
    assert outcome(record, failed=False, interrupted=False) == "landed by operator"
    assert exit_status("landed by operator", landed=True) == 4


def test_failsafe_counts_until_resumed_and_the_outcome_order() -> None:
    record = FlightRecord()
    record.status(_status(3, "swarm"), 1.0, "mission")
    lines = record.status(_status(3, "failsafe", error="offboard lost"), 2.0, "mission")
    assert lines == ["agent 3 in failsafe: offboard lost; "
                     "`visswarm-fly mission resume 3` takes it back when it is safe"]
    assert record.status(_status(3, "failsafe", error="offboard lost"), 2.5, "mission") == []
    assert record.unresolved_failsafes() == [3]
    assert outcome(record, failed=False, interrupted=False) == "failsafe"
    record.command(_command("resume", 10, sender="cli", target=3), False, 4.0, "mission")
    record.status(_status(3, "swarm", Ack(10, True, "", "resume")), 4.5, "mission")
    assert record.unresolved_failsafes() == []
    assert outcome(record, failed=False, interrupted=False) == "completed"
    assert exit_status("completed", landed=True) == 0
    assert exit_status("completed", landed=False) == 1  # not seen down: not a success
    record.command(_command("abort", 11, sender="cli"), False, 5.0, "mission")
    assert outcome(record, failed=False, interrupted=False) == "aborted"
    assert outcome(record, failed=True, interrupted=True) == "failed"
    assert exit_status("aborted", landed=False) == 3 and exit_status("failsafe", True) == 5


def test_an_error_with_changing_numbers_is_one_entry() -> None:
    record = FlightRecord()
    record.status(_status(1, "hold", error="ground station silent for 5.3 s"), 1.0, "mission")
    record.status(_status(1, "hold", error="ground station silent for 5.8 s"), 1.5, "mission")
    assert [e["kind"] for e in record.as_json()] == ["agent_error"]


def test_refusals_of_our_mission_orders_in_the_simulator_s_fields() -> None:
    record = FlightRecord()
    reason = "target only with the swarm on, state is hold"
    record.command(_command("swarm", 3, on=True), True, None, "switching the swarm on")
    record.command(_command("target", 4, position=(1.0, 2.0, 3.0)), True, 4.05, "mission")
    record.command(_command("release", 5, sender="cli"), False, 6.0, "mission")  # not ours
    record.command(_command("hold", 6), True, 7.0, "mission")  # ours, not a mission order
    record.status(_status(1, "swarm", Ack(3, True, "", "swarm")), None, "switching")
    record.status(_status(2, "hold", Ack(3, False, "swarm on only from hold", "swarm")), None,
                  "switching")
    record.status(_status(1, "hold", Ack(4, False, reason, "target")), 4.1, "mission")
    record.status(_status(2, "hold", Ack(4, False, reason, "target")), 4.1, "mission")
    record.status(_status(1, "hold", Ack(5, False, "release only", "release")), 6.1, "mission")
    record.status(_status(1, "hold", Ack(6, False, "no", "hold")), 7.1, "mission")
    orders = {3: (None, "swarm on (mission start)", 0.0), 4: (1, "too early", 4.0)}
    assert [r.as_json() for r in record.refusals(orders)] == [
        {"t": 0.0, "step": None, "name": "swarm on (mission start)", "agent": 2,
         "kind": "swarm", "reason": "swarm on only from hold"},
        *({"t": 4.05, "step": 1, "name": "too early", "agent": a, "kind": "target",
           "reason": reason} for a in (1, 2)),
    ]


def test_an_ack_that_overtakes_its_command_is_matched_when_the_command_arrives() -> None:
    """Another process's land and an agent's answer to it race each other to the station
    (seen on a loaded machine): the answer first, the command a moment later."""
    record = FlightRecord()
    answer = _status(2, "landing", Ack(7, True, "", "land"))
    assert record.status(answer, 9.6, "mission") == []  # its command not seen yet
    record.command(_command("land", 7, sender="cli"), False, 9.7, "mission")
    assert record.status(answer, 10.1, "mission") == ["agent 2: land from cli accepted"]
    assert record.status(answer, 10.6, "mission") == []
    assert record.as_json()[0]["acks"] == {"2": {"accepted": True, "reason": ""}}


def test_an_ack_of_a_command_never_recorded_is_given_up_after_a_while() -> None:
    from visswarm_fly.ground.record import ACK_TRIES

    record = FlightRecord()
    orphan = _status(1, "swarm", Ack(99, True, "", "speed"))
    for _ in range(ACK_TRIES):
        assert record.status(orphan, 1.0, "mission") == []
    # far too late: not matched
    record.command(_command("speed", 99, on=True), False, 12.0, "mission")
    assert record.status(orphan, 12.5, "mission") == []
    assert record.as_json()[0]["acks"] == {}
