"""What the agent reports: its `Status` (status/<id>, 2 Hz) and its run summary (the log).

Pure reads of the running `ControlLoop`; nothing here changes it except the status
sequence number.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from visswarm_fly.agent import lifecycle as lc
from visswarm_fly.fadar.messages import Status

if TYPE_CHECKING:
    from visswarm_fly.agent.ticker import ControlLoop


def _vec(value: Any) -> tuple[float, float, float] | None:
    if value is None:
        return None
    x, y, z = (float(v) for v in value)
    return (x, y, z)


def build_status(loop: ControlLoop) -> Status:
    """The next status message (positions ENU about the mission origin, m, m/s)."""
    s = loop.vehicle.snapshot()
    now = time.monotonic()
    loop.status_seq += 1
    target = loop.swarm.target if loop.life.state is lc.State.SWARM else None
    return Status(
        id=loop.id,
        seq=loop.status_seq,
        stamp=time.time(),
        state=str(loop.life.state),
        flight_mode=s.flight_mode,
        armed=s.armed,
        in_air=s.in_air,
        swarm_on=loop.life.swarm_on,
        target=target,
        position=_vec(s.position),
        velocity=_vec(np.clip(s.velocity, -99.0, 99.0)),  # the schema bounds speeds at 100
        neighbours={k: round(a, 3) for k, a in loop.table.ages(now).items()},
        loop_period=loop.timing.mean,
        loop_jitter=loop.timing.jitter,
        dropped=loop.dropped(),
        last_error=loop.last_error[:400],
        settings_hash=loop.mission.settings_hash(loop.id),
        ack=loop.last_ack,
        battery=None if s.battery is None else min(100.0, max(0.0, s.battery)),
    )


def run_summary(loop: ControlLoop) -> dict[str, Any]:
    """Loop-period percentiles, missed deadlines, ages (s) of the neighbour poses used.

    `age_*`: from the sender's stamp (when its autopilot's position reached it) to the
    moment of use; `receive_age_*`: from the pose's arrival at this agent.
    """
    summary: dict[str, Any] = dict(loop.timing.summary())
    kinds = (("age", loop.neighbour_ages), ("receive_age", loop.neighbour_receive_ages))
    for name, values in kinds:
        ages = np.asarray(values, dtype=float)
        if ages.size:
            summary[f"{name}_p50"] = float(np.percentile(ages, 50))
            summary[f"{name}_p99"] = float(np.percentile(ages, 99))
    return summary
