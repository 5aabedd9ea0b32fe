"""One-shot ground commands to a running swarm: status, target, release, land, abort, resume.

Each opens a Zenoh session, listens for `--wait` seconds (status), or sends one command and
waits that long for every addressed agent to acknowledge it in its status, printing each
answer (`agent K: resume accepted`, `agent K: resume refused: <reason>`). Exit status 0
when every addressed agent answered and accepted, 1 otherwise. A running `mission run`
sees these commands on cmd/* and puts them, with the answers, in its flight record.
Commands go out sealed by `codec` (signed with the ground key unless `--insecure`) and
statuses are shown only when it opens them and they decode; the others are counted by
reason (`dropped statuses: invalid 3`). An agent's text is shown through
`textsafe.printable` (no control sequence reaches the terminal). With keys, every one of
them hands out the key directory's revocation list as `mission run` does
(`RevocationHandout.at_start`: as it starts and once it hears the first agent), and drops
the statuses of the nodes it revokes; what it says of the list goes to stderr.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import Ack, Command, MessageError, Status, encode_command
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.fadar.session_port import Declared, ReceivedSample, Session
from visswarm_fly.ground.network_hint import nobody_seen
from visswarm_fly.ground.status_table import HEADER, agent_row
from visswarm_fly.orders import Order, Vec3, order_of
from visswarm_fly.security.revocations import RevocationHandout
from visswarm_fly.textsafe import printable
from visswarm_fly.timebase import SYSTEM_CLOCK, Clock


def _collect(
    session: Session, swarm: str, loop: asyncio.AbstractEventLoop, codec: Codec, clock: Clock,
    dropped: Counter[str],
) -> tuple[dict[int, Status], Declared]:
    """The latest status of each agent, kept up to date on `loop`, the others counted in
    `dropped` by reason; and the subscriber."""
    statuses: dict[int, Status] = {}

    def store(key: str, data: bytes) -> None:
        try:
            agent_id = keys.id_from_key(key, "status", swarm)
            status = decode_status(codec.open(key, data, clock.time()).payload)
        except MessageError as error:  # a bad status: counted, not shown
            dropped[error.reason] += 1
            return
        except ValueError:  # not a status key of this swarm
            dropped["invalid"] += 1
            return
        if status.id == agent_id:
            statuses[agent_id] = status
        else:
            dropped["invalid"] += 1

    def on_status(sample: ReceivedSample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        loop.call_soon_threadsafe(store, key, payload)

    return statuses, session.declare_subscriber(keys.status_all(swarm), on_status)


async def one_shot(
    args: argparse.Namespace, settings: ZenohSettings, codec: Codec = PLAIN
) -> int:
    """The command line's shell: open a session, carry the command out, print, close."""
    session: Session = await asyncio.to_thread(open_session, settings)
    try:
        position: Vec3 | None = None
        if args.mission_command == "target":
            x, y, z = args.position
            position = (x, y, z)
        order = one_shot_order(args.mission_command, position)
        agents = tuple(getattr(args, "agents", None) or ())  # `status` names none
        answer = await carry_out(session, args.swarm, order, agents, args.wait, codec,
                                 say=_to_stderr)
        for line in answer.lines:
            print(line)
        if answer.dropped:
            counts = ", ".join(f"{k} {n}" for k, n in sorted(answer.dropped.items()))
            print(f"dropped statuses: {counts}")
        if answer.nobody:
            print(nobody_seen(answer.nobody, args.swarm, settings))
        return 0 if answer.ok else 1
    finally:
        await asyncio.to_thread(session.close)


def one_shot_order(kind: str, position: Vec3 | None = None) -> Order | None:
    """The order the one-shot command `kind` sends (`position`: a target's, m local ENU);
    None for `status`, which only listens."""
    return None if kind == "status" else order_of(kind, position=position)


def _to_stderr(line: str) -> None:
    print(f"visswarm-fly mission: {printable(line)}", file=sys.stderr, flush=True)


def _silent(line: str) -> None:
    del line


@dataclass(frozen=True)
class Answer:
    """What a one-shot command got: the lines to show, whether every addressed agent
    answered and accepted, (when nobody was seen) what to say about it, and the statuses
    dropped by reason."""

    lines: tuple[str, ...]
    ok: bool
    nobody: str = ""
    dropped: dict[str, int] = field(default_factory=dict)


async def carry_out(
    session: Session, swarm: str, order: Order | None, agents: tuple[int, ...], wait: float,
    codec: Codec = PLAIN, clock: Clock = SYSTEM_CLOCK, say: Callable[[str], None] = _silent,
) -> Answer:
    """Send one command of `order` (to `agents`, or everyone) on an open `session` and wait
    up to `wait` s (of `clock`) for each addressed agent's acknowledgement in its status;
    `status` (`order` None) only listens that long. With keys, the revocation list is handed out
    meanwhile (`say`: what it says of it). The operator's code path, for real and
    rehearsed."""
    loop = asyncio.get_running_loop()
    dropped: Counter[str] = Counter()
    revocations = RevocationHandout.of(session, swarm, codec, say, every=None)
    if revocations is not None:  # secure mode: the list applied before any status is opened
        revocations.poll()
    statuses, subscriber = _collect(session, swarm, loop, codec, clock, dropped)
    hand_out = None
    if revocations is not None:  # ... and handed out, as `mission run` does
        hand_out = loop.create_task(revocations.at_start(lambda: bool(statuses), wait,
                                                         clock.monotonic))
    try:
        answer = await _send_and_wait(session, swarm, order, agents, wait, codec, clock,
                                      statuses)
    finally:
        if hand_out is not None:
            hand_out.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await hand_out
        subscriber.undeclare()
    return Answer(answer.lines, answer.ok, answer.nobody, dict(dropped))


def ack_line(agent_id: int, kind: str, ack: Ack | None) -> str:
    """One agent's answer to a `kind` command: `agent 2: resume refused: <reason>` (the
    reason through `textsafe.printable`)."""
    if ack is None:
        return f"agent {agent_id}: no acknowledgement"
    verdict = "accepted" if ack.accepted else "refused"
    why = f": {printable(ack.reason)}" if ack.reason else ""
    return f"agent {agent_id}: {kind} {verdict}{why}"


async def _send_and_wait(
    session: Session, swarm: str, order: Order | None, agents: tuple[int, ...], wait: float,
    codec: Codec, clock: Clock, statuses: dict[int, Status],
) -> Answer:
    import zenoh

    if order is None:
        await asyncio.sleep(wait)
        twice = {k for s in statuses.values() for k in s.compromised}
        rows = (agent_row(k, statuses[k], None, None, k in twice) for k in sorted(statuses))
        table = [HEADER, *rows]
        silent = "" if statuses else f"no agent answered within {wait:g} s"
        return Answer(tuple(table), bool(statuses), silent)
    await asyncio.sleep(min(1.0, wait / 2))  # let the agents' statuses arrive
    targets: list[int | Literal["all"]] = [*agents] if agents else [keys.ALL]
    seq = int(clock.time() * 1000)
    sent: dict[int | str, int] = {}
    for target in targets:
        seq += 1
        command = Command(seq=seq, stamp=clock.time(), sender="cli", target=target, order=order)
        key = keys.cmd_key(swarm, target)
        session.put(
            key,
            codec.seal(encode_command(command), command.stamp, key),
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.REAL_TIME,
        )
        sent[target] = seq
    expected = set(agents) if agents else set(statuses)
    deadline = clock.monotonic() + wait
    answers: dict[int, Status] = {}
    while clock.monotonic() < deadline and set(answers) != expected:
        await asyncio.sleep(0.05)
        for agent_id, status in statuses.items():
            seq_for = sent.get(agent_id, sent.get(keys.ALL))
            if status.ack is not None and status.ack.seq == seq_for:
                answers[agent_id] = status
                expected.add(agent_id)
    ok = bool(expected) and set(answers) == expected
    lines: list[str] = []
    for agent_id in sorted(expected | set(answers)):
        ack = answers[agent_id].ack if agent_id in answers else None
        lines.append(ack_line(agent_id, order.kind, ack))
        ok = ok and (ack is None or ack.accepted)
    nobody = "" if expected else f"{order.kind} sent; no agent status seen"
    return Answer(tuple(lines), ok, nobody)
