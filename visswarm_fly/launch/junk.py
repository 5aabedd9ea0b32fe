"""Bad network input for fault tests and the soak bench: junk for every key of a swarm, and
a raw zenoh-python peer that puts it (or anything else) on a real network.

Every junk payload fails to decode (so none of it is a spoofed but valid message): bytes
that are not JSON, JSON that is not an object, a wrong or missing schema version, wrong
types, unknown fields, out-of-range and non-finite numbers (the `NaN`/`Infinity`
literals and 1e999), deep nesting, and oversized payloads.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
from pathlib import Path

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.messages import (
    MAX_MESSAGE_BYTES,
    Command,
    Pose,
    Status,
    encode_command,
    encode_pose,
    encode_status,
)
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.orders import Heartbeat

ORIGIN_LAT, ORIGIN_LON, ORIGIN_ALT = 50.0764, 14.4180, 300.0


def _variants(valid: bytes, number_field: str) -> list[bytes]:
    """Ways to break one valid message (`number_field`: one of its numeric fields)."""
    base = json.loads(valid)

    def with_(**changes: object) -> bytes:
        return json.dumps({**base, **changes}).encode()

    text = json.dumps(base)
    needle = f'"{number_field}": {json.dumps(base[number_field])}'
    assert needle in text, (needle, text)
    return [
        b"", b"\x00\xff\xfe" * 40, b"not json at all", b"[1, 2, 3]", b'"a string"', b"{}",
        with_(v=99), with_(v="1"), json.dumps({k: v for k, v in base.items() if k != "v"}).encode(),
        with_(**{number_field: "twelve"}), with_(**{number_field: None}),
        with_(**{number_field: 1e300}), with_(surprise=1),
        text.replace(needle, f'"{number_field}": NaN').encode(),
        text.replace(needle, f'"{number_field}": Infinity').encode(),
        text.replace(needle, f'"{number_field}": 1e999').encode(),
        b"[" * 5_000 + b"]" * 5_000,  # deeper than the JSON parser's recursion limit
        valid[: len(valid) // 2],
    ]


def oversized(valid: bytes) -> bytes:
    """A payload just over the decoders' size limit (MAX_MESSAGE_BYTES)."""
    return b'{"v": 1, "pad": "' + b"a" * (MAX_MESSAGE_BYTES + 1024) + b'"}' + valid[:0]


def junk_payloads(swarm: str, now: float) -> dict[str, list[bytes]]:
    """Key -> junk payloads, for every key the agents and the ground station listen to
    (`now`: unix s, the stamps of the messages broken)."""
    pose = encode_pose(Pose(id=1, seq=1, stamp=now, lat=ORIGIN_LAT, lon=ORIGIN_LON,
                            alt=ORIGIN_ALT + 5.0, vel_ned=(0.0, 0.0, 0.0)))
    cmd = encode_command(Command(seq=1, stamp=now, sender="junk", target="all", order=Heartbeat()))
    status = encode_status(Status(id=1, seq=1, stamp=now, state="swarm"))
    junk: dict[str, list[bytes]] = {}
    for k in (1, 2, 3, 7, 99):
        junk[keys.pose_key(swarm, k)] = _variants(pose, "lat")
        junk[keys.status_key(swarm, k)] = _variants(status, "stamp")
    for target in (1, 2, 3, "all"):
        junk[keys.cmd_key(swarm, target)] = _variants(cmd, "stamp")
    junk[keys.mission_key(swarm)] = _variants(cmd, "stamp")
    junk[f"visswarm/{swarm}/pose/not-an-id"] = [pose]
    junk[f"visswarm/{swarm}/cmd/0"] = [cmd]
    return junk


class RawPeer:
    """A zenoh-python peer of its own (no listen) that puts what it is told, and counts it."""

    def __init__(self, swarm: str, endpoints: list[str], config_file: Path) -> None:
        self.swarm = swarm
        self.session = open_session(ZenohSettings(connect=tuple(endpoints),
                                                  config_file=str(config_file)))
        self.sent = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def put(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload)
        self.sent += 1

    def spray(self, junk: dict[str, list[bytes]], seconds: float, rounds_hz: float = 2.0) -> None:
        """An oversized payload on every key once, then every payload on every key,
        `rounds_hz` rounds a second, for `seconds` (blocking, on the wall clock)."""
        for key in junk:
            self.put(key, oversized(b""))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for key, payloads in junk.items():
                for payload in payloads:
                    self.put(key, payload)
            time.sleep(1.0 / rounds_hz)

    def stale_poses(self, agent_id: int, age: float, hz: float = 10.0) -> None:
        """Start putting `agent_id`'s pose stamped `age` s in the past (until close())."""

        def run() -> None:
            seq = 10**12  # far ahead of the real agent's: never dropped as out of order
            while not self._stop.wait(1.0 / hz):
                seq += 1
                pose = Pose(id=agent_id, seq=seq, stamp=time.time() - age, lat=ORIGIN_LAT,
                            lon=ORIGIN_LON, alt=ORIGIN_ALT + 5.0, vel_ned=(0.0, 0.0, 0.0))
                self.put(keys.pose_key(self.swarm, agent_id), encode_pose(pose))

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        with contextlib.suppress(Exception):
            self.session.close()
