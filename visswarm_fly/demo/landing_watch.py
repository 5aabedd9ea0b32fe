"""After an interrupted demo: watch the agents land before stopping them.

The ground station leaves within 5 s of an interrupt (it commands land and writes the run
directory without waiting for touch-down), so the demo, which owns the vehicles, watches
the agents' status on Zenoh (connecting to every agent, listening on nothing and sending
nothing) until every agent is idle and disarmed, or `timeout` s pass, or `give_up()`.
With the demo's `keys` it joins as the ground station (TLS, access control, signatures).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from pathlib import Path

from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.fadar.session_port import Session
from visswarm_fly.ground.link import GroundLink
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.security.node import load_node
from visswarm_fly.security.signed_codec import SignedCodec


def wait_until_down(
    mission_file: Path,
    zenoh_base: int,
    swarm: str,
    timeout: float,
    give_up: Callable[[], bool],
    keys: Path | None = None,
) -> bool:
    """True once every agent reports idle and disarmed (agent k on tcp/127.0.0.1:base+k,
    tls/ with `keys`)."""
    return asyncio.run(_until_down(mission_file, zenoh_base, swarm, timeout, give_up, keys))


async def _until_down(
    mission_file: Path,
    base: int,
    swarm: str,
    timeout: float,
    give_up: Callable[[], bool],
    keys: Path | None,
) -> bool:
    mission = load_mission(mission_file)
    settings = ZenohSettings(connect=tuple(f"tcp/127.0.0.1:{base + k}" for k in mission.agent_ids))
    codec: Codec = PLAIN
    if keys is not None:
        node = load_node(keys, "ground", swarm)
        settings, codec = node.zenoh_settings(settings), SignedCodec(node)
    session: Session = await asyncio.to_thread(open_session, settings)
    link = GroundLink(session, swarm, mission, asyncio.get_running_loop(), codec=codec)
    link.start(heartbeat_hz=None)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not give_up():
            now = time.monotonic()
            statuses = [link.fresh_status(i, now) for i in mission.agent_ids]
            if all(s is not None and s.state == "idle" and not s.armed for s in statuses):
                return True
            await asyncio.sleep(0.2)
        return False
    finally:
        link.close()
        await asyncio.to_thread(session.close)
