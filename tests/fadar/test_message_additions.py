"""Optional fields added within schema version 2: left out when unset, read when present."""

from __future__ import annotations

import json

import pytest

from visswarm_fly.fadar.message_decoding import decode_command, decode_status
from visswarm_fly.fadar.messages import Command, MessageError, Status, encode_command, encode_status
from visswarm_fly.orders import Hold, Release, Target


def test_unset_fields_are_not_on_the_wire() -> None:
    command = Command(seq=1, stamp=10.0, sender="ground", target=2, order=Release())
    body = json.loads(encode_command(command))
    assert "at" not in body
    status = json.loads(encode_status(Status(id=1, seq=1, stamp=10.0, state="idle")))
    added = {"clock_offset", "clock_spread", "late_commands", "command_delay", "pose_ages"}
    assert not added & set(status)


def test_the_execution_time_and_the_clock_figures_round_trip() -> None:
    command = Command(seq=1, stamp=10.0, sender="ground", target="all",
                      order=Target((1.0, 2.0, 3.0)), at=10.5)
    assert decode_command(encode_command(command)) == command
    status = Status(id=3, seq=4, stamp=10.0, state="swarm", clock_offset=-0.0123,
                    clock_spread=0.002, late_commands=2, command_delay=0.04,
                    pose_ages={2: 0.123, 4: -0.01})
    assert decode_status(encode_status(status)) == status


@pytest.mark.parametrize(
    "change",
    [
        {"late_commands": -1},
        {"late_commands": 1.5},
        {"clock_spread": -0.1},
        {"pose_ages": {"x": 0.1}},
        {"pose_ages": {"2": "old"}},
    ],
)
def test_bad_values_are_invalid(change: dict[str, object]) -> None:
    body = json.loads(encode_status(Status(id=1, seq=1, stamp=10.0, state="idle")))
    with pytest.raises(MessageError) as info:
        decode_status(json.dumps({**body, **change}))
    assert info.value.reason == "invalid"


def test_a_negative_execution_time_is_invalid() -> None:
    body = json.loads(encode_command(Command(seq=1, stamp=1.0, sender="g", target=1, order=Hold())))
    with pytest.raises(MessageError) as info:
        decode_command(json.dumps({**body, "at": -1.0}))
    assert info.value.reason == "invalid"
