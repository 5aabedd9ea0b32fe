"""`mission run`: set up the Zenoh link, the run directory and signals; fly; report.

A viewer of the running station (the live dashboard) is handed in by the command that
starts the run (`visswarm_fly.station_command`): the ground station does not know it."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
import threading
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Protocol

from visswarm_fly.errors import InputError
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.fadar.session_port import Session
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.ground.network_hint import nobody_seen
from visswarm_fly.ground.station import MissionStation, StationOptions
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.security.revocations import RevocationHandout
from visswarm_fly.textsafe import printable
from visswarm_fly.timebase import SYSTEM_CLOCK, Clock


class EventLog:
    """Timestamped event lines into `ground.log` of the run directory (optionally echoed).

    Each line goes through `textsafe.printable`: an agent's text in it (an error, a
    refusal's reason) can neither start a second line nor emit a control sequence."""

    def __init__(self, path: Path, echo: bool, clock: Clock = SYSTEM_CLOCK) -> None:
        self.file = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed in close())
        self.echo = echo
        self.clock = clock

    def __call__(self, text: str) -> None:
        line = f"{time.strftime('%H:%M:%S', time.localtime(self.clock.time()))} {printable(text)}"
        self.file.write(line + "\n")
        self.file.flush()
        if self.echo:
            print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        self.file.close()


class StationViewer(Protocol):
    """Something that watches a running station (the live dashboard) until closed."""

    async def close(self) -> None: ...


# Opens a viewer of the station once it exists, before the link starts (InputError: the
# viewer cannot start, e.g. its address is taken: the run ends before take-off).
OpenViewer = Callable[[MissionStation], Awaitable[StationViewer]]


def _ask_in_thread(loop: asyncio.AbstractEventLoop, station: MissionStation) -> None:
    """Read the pilot's answer (the live table shows the question); a daemon thread, so a
    pending question never blocks exit."""

    def ask() -> None:
        answer = sys.stdin.readline()
        loop.call_soon_threadsafe(station.answer, answer or "land")

    threading.Thread(target=ask, name="ctrl-c-question", daemon=True).start()


async def run_mission(
    args: argparse.Namespace,
    settings: ZenohSettings,
    codec: Codec = PLAIN,
    open_viewer: OpenViewer | None = None,
) -> int:
    mission = load_mission(args.mission)
    text = Path(args.mission).read_text(encoding="utf-8")
    out = (
        Path(args.out)
        if args.out
        else Path("runs") / (f"{mission.name}-{time.strftime('%Y%m%d-%H%M%S')}")
    )
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: --out: exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    tty = sys.stdout.isatty()
    say = EventLog(out / "ground.log", echo=False)  # a terminal shows them under the table
    loop = asyncio.get_running_loop()
    session: Session = await asyncio.to_thread(open_session, settings)
    link: GroundLink | None = None
    hand_out: asyncio.Task[None] | None = None
    viewer: StationViewer | None = None
    try:  # from here on the session is closed whatever happens (see fadar.session)
        link = GroundLink(session, args.swarm, mission, loop, codec=codec)
        hint = nobody_seen(
            f"no agent was seen within --ready-timeout {args.ready_timeout:g} s",
            args.swarm,
            settings,
        )
        options = StationOptions(
            out_dir=out, ready_timeout=args.ready_timeout, table=tty, nobody_hint=hint
        )
        station = MissionStation(mission, text, link, options, say)
        if open_viewer is not None:
            viewer = await open_viewer(station)
        interactive = tty and sys.stdin.isatty()
        ask = (lambda: _ask_in_thread(loop, station)) if interactive else None
        loop.add_signal_handler(signal.SIGINT, lambda: station.interrupt(ask))
        loop.add_signal_handler(signal.SIGTERM, lambda: station.interrupt(None))
        say(f"mission {mission.name} ({args.mission}), agents {list(mission.agent_ids)}")
        say(f"run directory {out}")
        link.start()
        revocations = RevocationHandout.of(session, args.swarm, codec, station.say)
        if revocations is not None:  # secure mode: the revocation list at 1 Hz
            hand_out = loop.create_task(revocations.run())
        code = await station.run()
    finally:
        if hand_out is not None:
            hand_out.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await hand_out
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
        if viewer is not None:
            await viewer.close()
        if link is not None:
            link.close()
        await asyncio.to_thread(session.close)
        say.close()
    print(f"run directory: {out}")
    print(json.dumps(station.summary, indent=2))
    if station.outcome != "completed" or code != 0:
        why = f": {printable(station.ending)}" if station.ending else ""
        print(f"mission run: {station.outcome}{why} (exit status {code})", file=sys.stderr)
    return code
