"""One-shot ground commands to a running swarm: status, target, release, land, abort, resume.

Each opens a Zenoh session, listens for `--wait` seconds (status), or sends one command and
waits that long for every addressed agent to acknowledge it in its status, printing each
answer (`agent K: resume accepted`, `agent K: resume refused: <reason>`). Exit status 0
when every addressed agent answered and accepted, 1 otherwise. A running `mission run`
sees these commands on cmd/* and puts them, with the answers, in its flight record.
Commands go out sealed by `codec` (signed with the ground key unless `--insecure`) and
statuses are shown only when it opens them.
"""

from __future__ import annotations

import argparse
import asyncio
import time
from typing import Any

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.messages import Command, Status, decode_status, encode_command
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.ground.network_hint import nobody_seen
from visswarm_fly.ground.status_table import HEADER, agent_row


def _collect(
    session: Any, swarm: str, loop: asyncio.AbstractEventLoop, codec: Codec
) -> dict[int, Status]:
    statuses: dict[int, Status] = {}

    def store(key: str, data: bytes) -> None:
        try:
            agent_id = keys.id_from_key(key, "status", swarm)
            status = decode_status(codec.open(key, data, time.time()).payload)
        except ValueError:  # MessageError is a ValueError: bad status, not shown
            return
        if status.id == agent_id:
            statuses[agent_id] = status

    def on_status(sample: Any) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        loop.call_soon_threadsafe(store, key, payload)

    session.declare_subscriber(keys.status_all(swarm), on_status)
    return statuses


async def one_shot(
    args: argparse.Namespace, settings: ZenohSettings, codec: Codec = PLAIN
) -> int:
    import zenoh

    loop = asyncio.get_running_loop()
    session: Any = await asyncio.to_thread(open_session, settings)
    try:
        statuses = _collect(session, args.swarm, loop, codec)
        if args.mission_command == "status":
            await asyncio.sleep(args.wait)
            print(HEADER)
            for agent_id in sorted(statuses):
                print(agent_row(agent_id, statuses[agent_id], None, None))
            if not statuses:
                silent = f"no agent answered within {args.wait:g} s"
                print(nobody_seen(silent, args.swarm, settings))
            return 0 if statuses else 1
        await asyncio.sleep(min(1.0, args.wait / 2))  # let the agents' statuses arrive
        fields: dict[str, Any] = {}
        if args.mission_command == "target":
            fields["position"] = tuple(args.position)
        targets: list[int | str] = list(args.agents) if args.agents else [keys.ALL]
        seq = int(time.time() * 1000)
        sent: dict[int | str, int] = {}
        for target in targets:
            seq += 1
            command = Command(seq=seq, stamp=time.time(), sender="cli", target=target,  # type: ignore[arg-type]
                              kind=args.mission_command, **fields)  # fmt: skip
            key = keys.cmd_key(args.swarm, target)
            session.put(
                key,
                codec.seal(encode_command(command), command.stamp, key),
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME,
            )
            sent[target] = seq
        expected = set(args.agents) if args.agents else set(statuses)
        deadline = time.monotonic() + args.wait
        answers: dict[int, Status] = {}
        while time.monotonic() < deadline and set(answers) != expected:
            await asyncio.sleep(0.05)
            for agent_id, status in statuses.items():
                seq_for = sent.get(agent_id, sent.get(keys.ALL))
                if status.ack is not None and status.ack.seq == seq_for:
                    answers[agent_id] = status
                    expected.add(agent_id)
        ok = bool(expected) and set(answers) == expected
        for agent_id in sorted(expected | set(answers)):
            ack = answers[agent_id].ack if agent_id in answers else None
            if ack is None:
                print(f"agent {agent_id}: no acknowledgement")
            else:
                verdict = "accepted" if ack.accepted else "refused"
                why = f": {ack.reason}" if ack.reason else ""
                print(f"agent {agent_id}: {args.mission_command} {verdict}{why}")
                ok = ok and ack.accepted
        if not expected:
            print(nobody_seen(f"{args.mission_command} sent; no agent status seen", args.swarm,
                              settings))  # fmt: skip
        return 0 if ok else 1
    finally:
        await asyncio.to_thread(session.close)
