"""An agent started without a mission says so (status `idle`, "no mission", at 2 Hz) and
takes the mission the ground hands out (secured: the hand-out is signed with the ground
key, the agent runs with its own key and checks every message), on virtual time with the
shipped code (tests/rehearsal/swarm.py). The in-memory bus has no TLS and no Zenoh access
control: the signatures are what is checked here."""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path
from typing import Any, cast

import pytest

from tests.agent.harness import log_events, write_mission
from tests.rehearsal.swarm import SWARM, VirtualGround, VirtualSwarm
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import Command, MessageError, encode_command
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.orders import order_of
from visswarm_fly.rehearsal.bus import Sample
from visswarm_fly.security.node import load_node
from visswarm_fly.security.signed_codec import SignedCodec

pytestmark = pytest.mark.timeout(120)

STATUS = 0.5  # s: the status's period (2 Hz), a mission or not
ID_CHECK = 1.5  # s: the start's look for another holder of its id (fadar.exchange.id_in_use)
HAND_OUT = 1.0  # s: the ground station re-sends the hand-out at 1 Hz
FENCE = {"min": [-50.0, -50.0, -1.0], "max": [50.0, 50.0, 30.0]}  # m, ENU


class SignedGround(VirtualGround):
    """The test's ground as `--keys` makes it: every command sealed with the ground's key,
    every status opened (checked) with its guard; the unsigned are dropped."""

    def __init__(self, swarm: VirtualSwarm, codec: SignedCodec) -> None:
        self.codec = codec
        super().__init__(swarm, heartbeat=True)

    def _on_status(self, sample: Sample) -> None:
        try:
            opened = self.codec.open(str(sample.key_expr), sample.payload.to_bytes(),
                                     self.world.clock.time())
            status = decode_status(opened.payload)
        except MessageError:
            return
        self.statuses[status.id] = status
        self.history.setdefault(status.id, []).append(status)

    def send_on(self, key: str, target: int | str, kind: str, at: float | None = None,
                **fields: Any) -> int:
        self.seq += 1
        command = Command(seq=self.seq, stamp=self.world.clock.time(), sender="test",
                          target=cast(Any, target), order=order_of(kind, **fields), at=at)
        self.session.put(key, self.codec.seal(encode_command(command), command.stamp, key))
        return self.seq


def test_agent_takes_the_handed_out_mission(tmp_path: Path, swarm_keys: Path) -> None:
    path = write_mission(tmp_path / "m.yaml", 1, observation={"noise_std": 0.01},
                         flight={"geofence": FENCE})  # a secured agent needs one
    expected = load_mission(path).settings_hash(1)
    # The vehicle's home under the mission's start; the agent starts without the mission.
    with VirtualSwarm(None, 1, tmp_path, agents=(), heartbeat=False, origin_of=path) as swarm:
        ground = SignedGround(swarm, SignedCodec(load_node(swarm_keys, "ground", SWARM)))
        node = swarm.start_agent(1, None)  # not run yet: it gets its key first (--keys)
        node.agent.options = dataclasses.replace(
            node.agent.options, codec=SignedCodec(load_node(swarm_keys, "agent-1", SWARM)))

        # Before the hand-out: idle, "no mission", at 2 Hz.
        s = ground.wait_for(1, lambda s: s.reason == "no mission", ID_CHECK + STATUS,
                            "no mission")
        assert s.state == "idle" and s.last_error == "no mission" and not s.settings_hash
        first = s
        s = ground.wait_for(1, lambda s: s.seq >= first.seq + 4, 4 * STATUS + 1e-3,
                            "2 Hz status")
        assert s.stamp - first.stamp <= 4 * STATUS + 1e-3  # 2 Hz (or more often)
        status = ground.command(1, "takeoff", altitude=5.0, timeout=STATUS)
        assert status.ack is not None and not status.ack.accepted
        assert status.ack.reason == "no mission" and status.state == "idle"
        assert swarm.agents[1].vehicle is None  # no mission: no autopilot link either

        async def hand_out() -> None:  # re-sent at 1 Hz, as the ground station does
            while True:
                await asyncio.sleep(HAND_OUT)
                ground.hand_out(path.read_text())

        ground.loop.create_task(hand_out(), name="hand-out")
        s = ground.wait_for(1, lambda s: s.state == "idle" and s.settings_hash == expected,
                            HAND_OUT + STATUS, "idle with a mission")
        assert s.reason == "" and s.last_error == ""
        assert list(tmp_path.glob("mission-*.yaml"))  # kept next to the run log
        # The run log says the agent runs secured (signatures checked).
        assert [e["secured"] for e in log_events(tmp_path, 1, "start")] == [True]
        status = ground.command(1, "hold")  # still a working agent
        assert status.ack is not None and not status.ack.accepted
