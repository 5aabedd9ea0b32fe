"""A silent Zenoh peer that records what a real flight's agents publish (statuses, poses)
on the wall clock: the eyes of a launched flight's checks (tests, soak bench)."""

from __future__ import annotations

import contextlib
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.geodesy import geodetic_to_enu
from visswarm_fly.fadar.message_decoding import decode_pose, decode_status
from visswarm_fly.fadar.messages import MessageError, Status
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.fadar.session_port import ReceivedSample
from visswarm_fly.mission.schema import Origin


@dataclass(frozen=True)
class Seen:
    """One status as the observer received it (monotonic s)."""

    at: float
    status: Status


class Observer:
    """A silent Zenoh peer (no heartbeat, no listen) connected to every agent: it records
    every status, and every pose as (monotonic s, id, ENU position m) for the pair check
    (independent of the ground station's trajectory.csv, which ends with the station)."""

    def __init__(self, endpoints: list[str], config_file: Path, origin: Origin,
                 swarm: str) -> None:
        self.session = open_session(ZenohSettings(connect=tuple(endpoints),
                                                  config_file=str(config_file)))
        self.origin = origin
        self.lock = threading.Lock()
        self.history: dict[int, list[Seen]] = defaultdict(list)
        self.poses: list[tuple[float, int, float, float, float]] = []
        self.speeds: list[tuple[float, int, float]] = []  # (monotonic s, id, horizontal m/s)
        self._subs = [
            self.session.declare_subscriber(keys.status_all(swarm), self._on_status),
            self.session.declare_subscriber(keys.pose_all(swarm), self._on_pose),
        ]

    def _on_pose(self, sample: ReceivedSample) -> None:  # Zenoh's thread: decode and append only
        try:
            pose = decode_pose(sample.payload.to_bytes())
        except MessageError:
            return
        e, n, u = geodetic_to_enu(pose.lat, pose.lon, pose.alt, self.origin)
        with self.lock:
            now = time.monotonic()
            self.poses.append((now, pose.id, float(e), float(n), float(u)))
            self.speeds.append((now, pose.id, float(np.hypot(pose.vel_ned[0], pose.vel_ned[1]))))

    def _on_status(self, sample: ReceivedSample) -> None:  # Zenoh's thread: only append
        try:
            status = decode_status(sample.payload.to_bytes())
        except MessageError:
            return
        with self.lock:
            self.history[status.id].append(Seen(time.monotonic(), status))

    def latest(self, agent_id: int) -> Seen | None:
        with self.lock:
            seen = self.history.get(agent_id)
            return seen[-1] if seen else None

    def since(self, agent_id: int, t0: float) -> list[Seen]:
        with self.lock:
            return [s for s in self.history.get(agent_id, []) if s.at >= t0]

    def wait_for(self, agent_id: int, predicate: Callable[[Status], bool], timeout: float,
                 what: str, since: float = 0.0) -> Seen:
        """The first status (received after `since`) that satisfies `predicate`."""
        end = time.monotonic() + timeout
        while True:
            for seen in self.since(agent_id, since):
                if predicate(seen.status):
                    return seen
            if time.monotonic() > end:
                raise AssertionError(
                    f"agent {agent_id}: no status with {what} within {timeout:.0f} s; "
                    f"last {self.latest(agent_id)}")
            time.sleep(0.1)

    def close(self) -> None:
        for sub in self._subs:
            with contextlib.suppress(Exception):
                sub.undeclare()
        self.session.close()
