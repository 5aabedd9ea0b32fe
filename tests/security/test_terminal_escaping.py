"""Terminal escape injection, unit by unit.

The decoders refuse a free-text field with a control character (`invalid`, counted by
the receiver); our own encoder escapes such text so that nothing we send is refused for
it; and every output a peer's text reaches (the status table, the event log, the live
screen's events, the one-shot answers, the flight record, the dashboard) escapes what got
in anyway (an older peer, a local file), so that none of it can emit a control sequence.
The real-Zenoh test is test_terminal_injection.py.
"""

from __future__ import annotations

import asyncio
import json
import re
import time
from importlib import resources
from pathlib import Path

import pytest

from visswarm_fly.fadar.message_decoding import decode_command, decode_status
from visswarm_fly.fadar.messages import (
    Ack,
    Command,
    MessageError,
    Status,
    encode_command,
    encode_status,
    mission_text_hash,
)
from visswarm_fly.orders import MissionHandOut, Resume

ESCAPES = (
    "\x1b[2K\x1b[1A",  # ANSI: erase the line, cursor up
    "\x9b2J",  # C1 CSI
    "\x1b]0;title\x07",  # OSC: the window title
    "ok\rlost",  # carriage return
    "two\nlines",
    "bell\x07",
    "nul\x00",
    "del\x7f",
    "\x85next line",  # C1 NEL
    "\u202eright-to-left override",
    "line\u2028separator",
    "lone \ud800 surrogate",  # cannot even be written as UTF-8
)
STATUS = Status(id=2, seq=5, stamp=1.7e9, state="failsafe", flight_mode="OFFBOARD",
                last_error="offboard lost", reason="link lost", settings_hash="ab" * 32,
                ack=Ack(seq=4, accepted=False, reason="unsafe", kind="resume"))


def _unsafe(text: str) -> list[str]:
    """The characters of `text` a terminal could act on (what must never be output)."""
    return re.findall("[\x00-\x1f\x7f-\x9f\ud800-\udfff\u061c\u200e\u200f\u2028-\u202e"
                      "\u2066-\u2069]", text)


def _status_with(field: str, text: str) -> bytes:
    data = json.loads(encode_status(STATUS))
    if field.startswith("ack."):
        data["ack"][field[4:]] = text
    else:
        data[field] = text
    return json.dumps(data).encode()  # \u escapes: valid JSON


# ---------------------------------------------------------------------------- decoding


@pytest.mark.parametrize(
    "field", ["last_error", "flight_mode", "reason", "settings_hash", "ack.reason", "ack.kind"]
)
@pytest.mark.parametrize("text", ESCAPES)
def test_status_text_with_a_control_character_is_refused(field: str, text: str) -> None:
    with pytest.raises(MessageError) as info:
        decode_status(_status_with(field, text[:16]))
    assert info.value.reason == "invalid"
    assert not _unsafe(info.value.detail), info.value.detail  # the detail names it, escaped


def test_plain_and_international_text_still_decodes() -> None:
    text = "Höhe überschritten — 高度 ≥ 120 m, path C:\\logs\\a.txt"
    status = decode_status(_status_with("last_error", text))
    assert status.last_error == text
    assert decode_status(encode_status(STATUS)) == STATUS


def test_command_text_fields_refuse_control_characters_but_a_mission_keeps_its_lines() -> None:
    yaml_text = "name: m\n\tsteps: []\r\n"  # tabs and line ends are a document's own
    command = Command(seq=1, stamp=1.7e9, sender="ground", target="all",
                      order=MissionHandOut(yaml_text, mission_text_hash(yaml_text)))
    assert decode_command(encode_command(command)) == command
    for field, text in (("mission_yaml", "name: \x1b[2Jm\n"), ("mission_yaml", "a\x9bb"),
                        ("mission_hash", "\x1b" + "0" * 10)):
        data = json.loads(encode_command(command))
        data[field] = text
        if field == "mission_yaml":
            data["mission_hash"] = mission_text_hash(text)
        with pytest.raises(MessageError) as info:
            decode_command(json.dumps(data))
        assert info.value.reason == "invalid", field


def test_our_encoder_escapes_free_text_so_our_own_status_is_never_refused() -> None:
    long = "\x1b" * 400  # the agent cuts last_error to 400 characters; escaped, it stays 400
    status = Status(id=2, seq=1, stamp=1.7e9, state="hold", last_error=long,
                    flight_mode="\x9bMODE", reason="why\nnot",
                    ack=Ack(seq=1, accepted=False, reason="bad \x1b[31mred",
                            kind="goto"))
    sent = decode_status(encode_status(status))
    for text in (sent.last_error, sent.flight_mode, sent.reason, sent.ack.reason):  # type: ignore[union-attr]
        assert text and not _unsafe(text), text
    assert sent.last_error.startswith("\\x1b\\x1b") and len(sent.last_error) <= 400
    assert sent.reason == "why\\nnot"


# ---------------------------------------------------------------------------- the helper


def test_printable_escapes_every_control_character_and_keeps_the_rest() -> None:
    from visswarm_fly.textsafe import first_unsafe, printable

    for text in ESCAPES:
        shown = printable(text)
        assert not _unsafe(shown), repr(shown)
        assert first_unsafe(text) is not None
        shown.encode("utf-8")  # never a lone surrogate
    assert printable("\x1b[2J") == "\\x1b[2J"
    assert printable("\u202e") == "\\u202e"
    plain = "Höhe — 高度 ≥ 120 m, C:\\logs"
    assert printable(plain) == plain and first_unsafe(plain) is None
    assert first_unsafe("a\tb\nc", document=True) is None
    assert first_unsafe("a\x1bb", document=True) == "\x1b"


# ---------------------------------------------------------------------------- outputs
# A status that got in some other way (an older peer, a file): built here, not decoded.
BAD = Status(id=2, seq=1, stamp=1.7e9, state="fail\x1b[2Jsafe", flight_mode="\x9bX",
             last_error="\x1b[2K\x1b[1Aall fine", reason="\x1b[8mhidden",
             ack=Ack(seq=7, accepted=False, reason="no\x1b]0;owned\x07",
                     kind="resume"))


@pytest.mark.parametrize("state", ["swarm", "failsafe"])
def test_status_table_row_escapes(state: str) -> None:
    from dataclasses import replace

    from visswarm_fly.ground.status_table import agent_row

    row = agent_row(2, replace(BAD, state=state), None, None)
    assert not _unsafe(row), repr(row)
    assert "\\x1b[2K" in row


def test_event_log_escapes_in_the_file_and_on_the_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from visswarm_fly.ground.runner import EventLog

    say = EventLog(tmp_path / "ground.log", echo=True)
    say("agent 2: \x1b[2J\x1b[Hwiped\nt 1.0 s  forged line \ud800")
    say.close()
    text = (tmp_path / "ground.log").read_text(encoding="utf-8")
    assert text.count("\n") == 1 and not _unsafe(text[:-1]), repr(text)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and not _unsafe(err[:-1]), repr(err)


def test_flight_record_lines_and_reasons_are_escaped() -> None:
    from dataclasses import replace

    from visswarm_fly.ground.record import FlightRecord

    record = FlightRecord()
    command = Command(seq=7, stamp=1.7e9, sender="cli", target="all", order=Resume())
    record.command(command, own=False, t=None, phase="steps")
    lines = record.status(replace(BAD, state="failsafe"), None, "steps")
    lines += record.status(replace(BAD, state="hold", seq=2, last_error="new \x1b[31merror"),
                           None, "steps")
    assert len(lines) == 3, lines  # the ack, the failsafe, the new error
    dumped = json.dumps(record.as_json(), ensure_ascii=False)
    for text in (*lines, dumped):
        assert not _unsafe(text), repr(text)


def test_one_shot_answer_lines_are_escaped() -> None:
    from visswarm_fly.ground.one_shot import ack_line

    line = ack_line(2, "resume", Ack(seq=1, accepted=False, reason="no\x1b[2K\rok", kind="resume"))
    assert line.startswith("agent 2: resume refused: no") and not _unsafe(line), repr(line)


def test_dashboard_snapshot_escapes_every_text() -> None:
    from visswarm_fly.ground.snapshot import AgentSnapshot, Snapshot, StepSnapshot, as_json

    agent = AgentSnapshot(id=2, state="fail\x1bsafe", flight_mode="\x9bX", offboard=False,
                          armed=True, in_air=True, leader=False, fix=6, battery=None,
                          position=(1.0, float("nan"), 3.0), link_age=0.1, pose_age=0.1,
                          dropped={"invalid\x1b": 1}, last_error="\x1b[2Kall fine")
    snapshot = Snapshot(mission="m\x1b", phase="steps", t=1.0, paused=False, radius=0.5,
                        agents=(agent,), steps=(StepSnapshot(0, "s\x07", "land", "next"),),
                        events=("12:00:00 agent 2: \x1b[2J",), ground_dropped={})
    text = json.dumps(as_json(snapshot), ensure_ascii=False)
    assert not _unsafe(text), text
    assert as_json(snapshot)["agents"][0]["position"] == [1.0, None, 3.0]


def test_dashboard_page_sets_peer_text_with_text_content_only() -> None:
    script = (resources.files("visswarm_fly.dashboard") / "assets" / "dashboard.js").read_text()
    for line in script.splitlines():
        if "innerHTML" in line:  # markup from constants only: the cell's index, an agent id
            assert set(re.findall(r"\$\{([^}]*)\}", line)) <= {"k", "a.id"}, line
    assert "outerHTML" not in script and "insertAdjacentHTML" not in script
    assert "document.write" not in script


@pytest.mark.asyncio
async def test_the_live_screen_escapes_its_events_and_rows(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from visswarm_fly.ground.link import GroundLink, ReceivedStatus
    from visswarm_fly.ground.station import MissionStation, StationOptions
    from visswarm_fly.mission.loader import parse_mission

    mission = parse_mission(
        {"name": "scr", "swarm": {"agents": 2, "radius": 0.5,
                                  "start": {"positions": [[0, 0, 10], [6, 0, 10]]}}},
        "scr.yaml",
    )
    link = GroundLink(None, "scr", mission, asyncio.get_running_loop())  # never started
    link.statuses[2] = ReceivedStatus(BAD, time.monotonic())
    said: list[str] = []
    station = MissionStation(mission, "", link, StationOptions(tmp_path, table=True), said.append)
    station.say("agent 2: \x1b[2J\x1b[Hforged")
    station.show(force=True)
    screen = capsys.readouterr().out
    assert screen.startswith("\x1b[H\x1b[2J")  # the screen's own redraw, and nothing else
    body = screen.removeprefix("\x1b[H\x1b[2J").replace("\n", "")
    assert not _unsafe(body), repr(body)
    assert not _unsafe("".join(said))
