"""The live status table of the ground station (plain text; the caller decides where it goes).

An agent's own text (state, flight mode, error) is shown through `textsafe.printable`:
whatever it holds, a row is one line that moves no cursor and repaints no other row.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from visswarm_fly.fadar.messages import Status
from visswarm_fly.fadar.neighbour_table import Neighbour
from visswarm_fly.textsafe import printable

if TYPE_CHECKING:
    from visswarm_fly.ground.swarm_view import SwarmView

HEADER = (
    f"{'id':>3} {'state':<10} {'mode':<10} {'arm':<3} {'air':<3} "
    f"{'x':>7} {'y':>7} {'z':>6} {'nbrs':>4} {'link s':>6} {'drop':>5}  error"
)


def _fmt(value: float | None, width: int, digits: int = 1) -> str:
    if value is None or not math.isfinite(value):
        return "-".rjust(width)
    return f"{value:{width}.{digits}f}"


def agent_row(
    agent_id: int,
    status: Status | None,
    pose: Neighbour | None,
    link_age: float | None,
    key_in_use_twice: bool = False,
) -> str:
    """One agent's line: state, position (ENU m, from its pose or else its status),
    neighbours seen, link age (s), its last error (an agent in `failsafe`: the reason in
    full and the command that takes it back; an agent whose key is heard from two
    processes at once: that, and the command that revokes it)."""
    x = y = z = None
    if pose is not None:
        x, y, z = pose.position
    elif status is not None and status.position is not None:
        x, y, z = status.position  # the agent's own report (one-shot `mission status`)
    if status is None:
        return f"{agent_id:>3} {'?':<10} {'':<10} {'':<3} {'':<3} {_fmt(x, 7)} {_fmt(y, 7)} " + (
            f"{_fmt(z, 6)} {'-':>4} {_fmt(link_age, 6)} {'-':>5}  no status"
        )
    dropped = sum(status.dropped.values())
    last_error = printable(status.last_error)
    error = last_error[:40]
    if status.state == "failsafe":  # the reason in full, and the way back
        error = f"{last_error or 'no reason given'} (mission resume {agent_id})"
    if key_in_use_twice:
        error = f"KEY IN USE TWICE: keys revoke DIR --ids {agent_id}; {error}"
    state, mode = printable(status.state)[:10], printable(status.flight_mode)[:10]
    return (
        f"{agent_id:>3} {state:<10} {mode:<10} "
        f"{'yes' if status.armed else 'no':<3} {'yes' if status.in_air else 'no':<3} "
        f"{_fmt(x, 7)} {_fmt(y, 7)} {_fmt(z, 6)} {len(status.neighbours):>4} "
        f"{_fmt(link_age, 6)} {dropped:>5}  {error}"
    )


def render(
    title: str,
    rows: Sequence[str],
    dmin: float | None,
    speed: float | None,
    com: Sequence[float] | None,
) -> str:
    """The whole table: a title line, swarm metrics, the header and one row per agent."""
    com_text = "-" if com is None else "(" + ", ".join(f"{c:.1f}" for c in com) + ")"
    metrics = f"dmin {_fmt(dmin, 0)} m   swarm speed {_fmt(speed, 0, 2)} m/s   COM {com_text}"
    return "\n".join([title, metrics, HEADER, *rows])


def screen(title: str, view: SwarmView, now: float) -> str:
    """The live table of `mission run`: every agent's row and the metrics of those flying."""
    import numpy as np

    from visswarm_fly.ground import plan

    statuses, link = view.statuses(), view.link
    twice = {*link.poses.speakers.compromised(now),
             *(k for s in statuses.values() if s is not None for k in s.compromised)}
    rows = [
        agent_row(i, statuses[i], link.poses.latest(i), link.link_age(i, now), i in twice)
        for i in view.ids
    ]
    poses = view.flying_poses()
    com, speed = plan.swarm_state(poses)
    dmin = None
    if len(poses) >= 2:
        from visswarm_fly.core import metrics

        dmin = float(metrics.d_min(np.array([p.position for p in poses])))
    return render(title, rows, dmin, speed, None if com is None else [float(c) for c in com])
