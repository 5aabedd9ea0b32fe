"""What a receiver's control tick would draw, against the truth: for bench_agent.py.

A silent Zenoh peer subscribes every agent's pose; on a 30 Hz tick of its own (the agents'
control rate) it takes the latest pose of each vehicle, draws it with latency compensation
(`fadar.compensation.compensate`, horizon as the mission's) and without, and compares both
with where the in-process SITL fleet says the vehicle is at that instant (one machine, so
the host clock is the agents' clock: the SITL stub's SYSTEM_TIME is host time). Records,
per (tick, vehicle): the pose age (s, from the sender's stamp), the compensated and the
uncompensated position error (m), and whether compensation kept it (age ≤ horizon).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.compensation import compensate
from visswarm_fly.fadar.geodesy import geodetic_to_enu
from visswarm_fly.fadar.message_decoding import decode_pose
from visswarm_fly.fadar.messages import MessageError, Pose
from visswarm_fly.fadar.session_port import ReceivedSample, Session
from visswarm_fly.mission.schema import Origin
from visswarm_fly.sitl import Fleet

TICK = 1.0 / 30.0  # s


class PoseProbe:
    """Start with `start()`, stop with `stop()`; `figures()` gives the p50/p99 summary."""

    def __init__(self, session: Session, swarm: str, fleet: Fleet, origin: Origin,
                 horizon: float = 0.5) -> None:
        self.fleet, self.origin, self.horizon = fleet, origin, horizon
        self.lock = threading.Lock()
        self.latest: dict[int, Pose] = {}
        self.rows: list[tuple[float, float, float, bool]] = []  # age, comp err, raw err, kept
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pose-probe", daemon=True)
        self._sub = session.declare_subscriber(keys.pose_all(swarm), self._on_pose)

    def _on_pose(self, sample: ReceivedSample) -> None:  # Zenoh's thread: decode and store only
        try:
            pose = decode_pose(sample.payload.to_bytes())
        except MessageError:
            return
        with self.lock:
            self.latest[pose.id] = pose

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self._sub.undeclare()

    def _run(self) -> None:
        while not self._stop.wait(TICK):
            with self.lock:
                poses = list(self.latest.values())
            if not poses:
                continue
            now = time.time()
            truth = {}
            for pose in poses:
                state = self.fleet.vehicles[pose.id - 1].state
                g = state.geodetic
                truth[pose.id] = geodetic_to_enu(g.lat, g.lon, g.alt, self.origin)
            shared = np.array([geodetic_to_enu(p.lat, p.lon, p.alt, self.origin) for p in poses])
            vel = np.array([(p.vel_ned[1], p.vel_ned[0], -p.vel_ned[2]) for p in poses])
            stamps = np.array([p.stamp for p in poses])
            drawn = compensate(shared, vel, stamps, now, self.horizon)
            rows = []
            for i, pose in enumerate(poses):
                true = np.asarray(truth[pose.id])
                rows.append((float(drawn.ages[i]),
                             float(np.linalg.norm(drawn.positions[i] - true)),
                             float(np.linalg.norm(shared[i] - true)), bool(drawn.kept[i])))
            self.rows.extend(rows)

    def figures(self) -> dict[str, float]:
        """Pose age p50/p99 (s) and position error p50/p99 (m), compensated (kept rows) and
        not, over every (tick, vehicle) since `start()`."""
        if not self.rows:
            return {}
        a = np.array(self.rows)
        kept = a[:, 3] > 0.5
        return {
            "samples": float(len(a)),
            "age_p50": float(np.percentile(a[:, 0], 50)),
            "age_p99": float(np.percentile(a[:, 0], 99)),
            "comp_err_p50": float(np.percentile(a[kept, 1], 50)) if kept.any() else np.nan,
            "comp_err_p99": float(np.percentile(a[kept, 1], 99)) if kept.any() else np.nan,
            "raw_err_p50": float(np.percentile(a[:, 2], 50)),
            "raw_err_p99": float(np.percentile(a[:, 2], 99)),
            "dropped": float(1.0 - kept.mean()),
        }
