"""Terminal escape injection, on real Zenoh.

A compromised agent-2 (its genuine certificate and signing key, on TLS with the swarm's
access control) puts statuses on its own status/2 whose free text carries terminal
control sequences: erase the line and move the cursor up (repaint another agent's row),
conceal text, set the window title, a lone C1 CSI, a carriage return. The ground
station's link drops each as `invalid` and counts it; a one-shot `mission status` drops
and counts them too and prints nothing of them. The unit tests of the decoder and of each
output are in test_terminal_escaping.py.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.ports import SECURITY, free_port_block
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.session import ZenohSettings, loopback_settings, open_session
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.one_shot import one_shot
from visswarm_fly.ground.record import FlightRecord
from visswarm_fly.ground.runner import EventLog
from visswarm_fly.ground.status_table import agent_row
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.security.keydir import KeyDir
from visswarm_fly.security.node import load_node
from visswarm_fly.security.signed_codec import SignedCodec
from visswarm_fly.security.zenoh_config import secure_settings

pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]

SWARM = "ansi"
AGENTS = 2
JOIN = 60.0  # s: generous, the machine is busy
MISSION = parse_mission(
    {"name": "ansi", "swarm": {"agents": AGENTS, "radius": 0.5,
                               "start": {"positions": [[0, 0, 10], [6, 0, 10]]}}},
    "ansi.yaml",
)
# What agent-2 puts in its free text, one status each: field -> text.
ATTACKS: tuple[tuple[str, str], ...] = (
    ("last_error", "\x1b[2K\x1b[1A  1 swarm      OFFBOARD   yes yes  all fine"),  # agent 1's row
    ("reason", "\x1b[8mfailsafe hidden"),  # concealed text
    ("flight_mode", "\x9b2J"),  # C1 CSI: clear the screen
    ("ack_reason", "\x1b]0;owned\x07"),  # the terminal window's title
    ("last_error", "all fine\rlink lost"),  # overwrite the start of the line
)
MARKER = "agent-2 honest now"
CONTROL = frozenset(chr(c) for c in (*range(0x20), *range(0x7F, 0xA0)))


def _raw_status(seq: int, field: str, text: str) -> bytes:
    """A status as an attacker writes it (not with our encoder), `text` in `field`."""
    body: dict[str, Any] = {"v": 2, "id": 2, "seq": seq, "stamp": time.time(), "state": "failsafe"}
    if field == "ack_reason":
        body["ack"] = {"seq": 1, "accepted": False, "reason": text, "kind": "resume"}
    else:
        body[field] = text
    return json.dumps(body).encode()


def _clean(text: str) -> bool:
    return not CONTROL & set(text)


def secured(keydir: KeyDir, settings: ZenohSettings, node: str) -> ZenohSettings:
    return secure_settings(settings, keydir, node, SWARM)


class Attacker:
    """Agent-2's key in a session of this test: puts statuses on status/2, signed."""

    def __init__(self, keydir: KeyDir, base: int) -> None:
        self.codec = SignedCodec(load_node(keydir.path, "agent-2", SWARM))
        self.session = open_session(secured(keydir, loopback_settings(base, 2, AGENTS), "agent-2"))
        self.key = keys.status_key(SWARM, 2)
        self.seq = 0

    def put(self, field: str, text: str) -> None:
        self.seq += 1
        stamp = time.time()
        self.session.put(self.key, self.codec.seal(_raw_status(self.seq, field, text), stamp,
                                                   self.key))

    def round(self) -> None:
        """Every attack, then an honest status (the marker: in order behind them)."""
        for field, text in ATTACKS:
            self.put(field, text)
        self.put("last_error", MARKER)


@pytest.fixture
def base() -> int:
    return free_port_block(AGENTS + 2, *SECURITY)


@pytest.fixture
def attacker(keydir: KeyDir, base: int) -> Iterator[Attacker]:
    evil = Attacker(keydir, base)
    yield evil
    evil.session.close()


@pytest.mark.asyncio
async def test_the_ground_link_drops_and_counts_escapes_and_shows_none(
    keydir: KeyDir, base: int, attacker: Attacker, tmp_path: Path
) -> None:
    loop = asyncio.get_running_loop()
    settings = secured(keydir, loopback_settings(base, 0, AGENTS), "ground")
    session = await asyncio.to_thread(open_session, settings)
    link = GroundLink(session, SWARM, MISSION, loop,
                      codec=SignedCodec(load_node(keydir.path, "ground", SWARM)))
    record, log_path = FlightRecord(), tmp_path / "ground.log"
    say = EventLog(log_path, echo=False)
    seen: list[str] = []  # every status text that reached the station's listeners
    link.status_listeners.append(
        lambda s: seen.extend(
            [s.last_error, s.reason, s.flight_mode, s.ack.reason if s.ack else ""]
        )
    )
    link.status_listeners.append(lambda s: [say(line) for line in record.status(s, None, "ready")])
    try:
        link.start(heartbeat_hz=None)
        deadline = time.monotonic() + JOIN
        while 2 not in link.statuses:  # the sessions find each other (honest statuses)
            assert time.monotonic() < deadline, "agent-2's statuses never arrived"
            attacker.put("last_error", "joining")
            await asyncio.sleep(0.2)
        before = dict(link.dropped)
        await asyncio.to_thread(attacker.round)
        while link.statuses[2].status.last_error != MARKER:
            assert time.monotonic() < deadline, "the marker never arrived"
            await asyncio.sleep(0.05)
        dropped = dict(link.dropped)
        row = agent_row(2, link.statuses[2].status, None, None)
    finally:
        link.close()
        say.close()
        await asyncio.to_thread(session.close)
    # Zenoh keeps one key's samples in order: every attack arrived before the marker
    assert dropped.get("invalid", 0) - before.get("invalid", 0) == len(ATTACKS), dropped
    assert all(_clean(text) for text in seen), seen
    assert _clean(row) and MARKER in row
    log = log_path.read_text(encoding="utf-8")
    assert _clean(log.replace("\n", "")), log
    assert "owned" not in log and "hidden" not in log and "all fine" not in log


@pytest.mark.asyncio
async def test_one_shot_status_drops_and_counts_escapes_and_prints_none(
    keydir: KeyDir, base: int, attacker: Attacker, capsys: pytest.CaptureFixture[str]
) -> None:
    stop = threading.Event()

    def attack() -> None:  # statuses at ~5 Hz while `mission status` listens
        while not stop.is_set():
            attacker.round()
            attacker.put("last_error", "\x1b[2J\x1b[Heverything is fine")  # the latest
            stop.wait(0.2)

    attacking = threading.Thread(target=attack, name="attacker", daemon=True)
    attacking.start()
    connect = ZenohSettings(connect=(f"tcp/127.0.0.1:{base + 2}",))
    args = argparse.Namespace(mission_command="status", swarm=SWARM, wait=8.0, agents=None)
    try:
        code = await one_shot(args, secured(keydir, connect, "ground"),
                              SignedCodec(load_node(keydir.path, "ground", SWARM)))
    finally:
        stop.set()
        await asyncio.to_thread(attacking.join, 10.0)
    out = capsys.readouterr()
    assert code == 0, out
    assert _clean(out.out.replace("\n", "")) and _clean(out.err.replace("\n", "")), out
    rows = [line for line in out.out.splitlines() if line.lstrip().startswith("2 ")]
    assert len(rows) == 1 and MARKER in rows[0], out.out
    assert "everything is fine" not in out.out and "owned" not in out.out
    dropped = [line for line in out.out.splitlines() if line.startswith("dropped statuses:")]
    assert len(dropped) == 1 and "invalid" in dropped[0], out.out
