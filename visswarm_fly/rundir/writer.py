"""`RunWriter`: streams trajectory and metric rows to CSV and closes with summary.json + plots.

Units: seconds, metres (local ENU), m/s. See the package docstring for the file layout.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from visswarm_fly import __version__
from visswarm_fly.core import metrics
from visswarm_fly.core.metrics import Candidates
from visswarm_fly.json_value import JsonObject
from visswarm_fly.mission import schema
from visswarm_fly.mission.schema import LandAction, ReleaseAction, TargetAction
from visswarm_fly.rundir.csv_rows import ROW_BYTES, format_trajectory_rows
from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS, WORLD_METRICS_COLUMNS
from visswarm_fly.rundir.plots import redraw

SAFETY_DISTANCE = metrics.SAFETY_DISTANCE  # m, centre to centre (docs/model.md, section 5)

_TRAJECTORY_ROW = "%.4f,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f\n"
_METRICS_ROW = ",".join(["%.4f"] * len(METRICS_COLUMNS)) + "\n"
_WORLD_ROW = ",%.4f,%.4f,%d\n"

FloatArray = npt.NDArray[np.float64]


class RunWriter:
    """Writes one run directory; rows are flushed to disk as they are added.

    `agent_ids` are all the agents of the mission (the summary's `agents` count, and the
    ids assumed by `add_metrics` when it is given no ids).

    `final_com` (summary) is defined here once for the simulator and for flight: the centre
    of mass of every agent's last known position (from trajectory or metrics rows), so an
    agent that landed early still counts where it stands. It is NOT the com of the last
    metrics row, which holds only the agents still in the swarm.

    `world` (a mission with a world): metrics.csv has `WORLD_METRICS_COLUMNS` too, whose
    values each `add_metrics` call gives (`world=`).
    """

    def __init__(
        self, out_dir: Path | str, mission_name: str, agent_ids: Sequence[int], *,
        world: bool = False,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.mission_name = mission_name
        self.agent_ids = tuple(int(i) for i in agent_ids)
        # Binary: the compiled row formatter hands over bytes (ASCII, "\n" line ends).
        self._trajectory: IO[bytes] = open(self.out_dir / "trajectory.csv", "wb")  # noqa: SIM115
        self._metrics: IO[str] = open(self.out_dir / "metrics.csv", "w", encoding="ascii")  # noqa: SIM115
        self._trajectory.write((",".join(TRAJECTORY_COLUMNS) + "\n").encode("ascii"))
        self.world = world
        columns = METRICS_COLUMNS + (WORLD_METRICS_COLUMNS if world else ())
        self._metrics.write(",".join(columns) + "\n")
        self._row_buffer = np.zeros(0, dtype=np.uint8)
        self._close_pairs: set[tuple[int, int]] = set()
        self._min_dmin = math.inf
        self._sum_davgmin = 0.0
        self._count_davgmin = 0
        self._last_t = 0.0
        self._first_t: float | None = None
        # Last known position of each agent, indexed by id (nan: never seen).
        self._last_position: FloatArray = np.full((max(self.agent_ids, default=0) + 1, 3), np.nan)
        self._seen = np.zeros(self._last_position.shape[0], dtype=bool)
        self._steps: list[dict[str, object]] = []
        self._closed = False

    # ------------------------------------------------------------------ rows

    def add_trajectory(
        self,
        t: float,
        ids: Sequence[int] | npt.NDArray[np.integer[Any]],
        positions: npt.ArrayLike,
        velocities: npt.ArrayLike,
    ) -> None:
        """One `t,id,x,y,z,vx,vy,vz` row per agent in `ids` (positions/velocities (n, 3))."""
        p = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
        v = np.ascontiguousarray(velocities, dtype=np.float64).reshape(-1, 3)
        n = p.shape[0]
        if n == 0:
            return
        row_ids = np.ascontiguousarray(ids, dtype=np.int64)
        if self._row_buffer.shape[0] < ROW_BYTES * n:
            self._row_buffer = np.zeros(ROW_BYTES * n, dtype=np.uint8)
        length = format_trajectory_rows(t, row_ids, p, v, self._row_buffer)
        if length >= 0:
            self._trajectory.write(self._row_buffer[:length].data)
        else:  # a value the compiled formatter does not take (nan, huge): the %-format
            rows = "".join(
                _TRAJECTORY_ROW % (t, i, *a, *b)
                for i, a, b in zip(row_ids.tolist(), p.tolist(), v.tolist(), strict=True)
            )
            self._trajectory.write(rows.encode("ascii"))
        self._note_positions(row_ids, p)
        self._note_time(t)

    def add_metrics(
        self,
        t: float,
        positions: npt.ArrayLike,
        velocities: npt.ArrayLike,
        ids: Sequence[int] | npt.NDArray[np.integer[Any]] | None = None,
        *,
        candidates: Candidates | None = None,
        world: tuple[float, float, int] | None = None,
    ) -> metrics.SwarmMetrics | None:
        """One metrics row for the agents given (the swarm: landed agents left out by the caller).

        `ids` name the rows of `positions` for counting distinct close pairs; without them
        the rows are taken to be `agent_ids` in order. With fewer than two agents the
        distances are `nan`. Returns the metrics written (None when no agent was given).
        `candidates` (optional, over these rows): lists that hold every agent within their
        radius of each row (a large swarm's nearest distances then cost N·k, not a tree).
        The values are `core.metrics.metrics_and_close_pairs` (the one implementation).
        A tick whose davgmin is undefined (nan: a non-finite pose) is left out of the
        summary's mean, as its nan dmin is left out of the minimum.
        `world` (a writer with world columns): (closest_obstacle m, closest_outsider m,
        contacts so far) of this tick, nan where there was nothing to measure.
        """
        p = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
        v = np.ascontiguousarray(velocities, dtype=np.float64).reshape(-1, 3)
        n = p.shape[0]
        if n == 0:
            row = _METRICS_ROW % ((t,) + (math.nan,) * (len(METRICS_COLUMNS) - 1))
            self._metrics.write(self._with_world(row, world) if self.world else row)
            self._note_time(t)
            return None
        now, close = metrics.metrics_and_close_pairs(p, v, SAFETY_DISTANCE, candidates)
        row_ids = np.asarray(self.agent_ids if ids is None else ids, dtype=np.int64)
        self._note_positions(row_ids, p)
        if len(close):
            for i, j in close.tolist():
                a, b = int(row_ids[i]), int(row_ids[j])
                self._close_pairs.add((min(a, b), max(a, b)))
        if now.dmin < self._min_dmin:  # false for nan (fewer than two agents, bad pose)
            self._min_dmin = now.dmin
        if math.isfinite(now.davgmin):
            self._sum_davgmin += now.davgmin
            self._count_davgmin += 1
        vx, vy, vz = now.velocity.tolist()
        cx, cy, cz = now.com.tolist()
        row = _METRICS_ROW % (
            t, now.dmin, now.davgmin, now.polarization, vx, vy, vz, now.speed, cx, cy, cz
        )
        self._metrics.write(self._with_world(row, world) if self.world else row)
        self._note_time(t)
        return now

    def _with_world(self, row: str, world: tuple[float, float, int] | None) -> str:
        """`row` (ending in a newline) with this tick's world columns."""
        obstacle, outsider, contacts = world if world is not None else (math.nan, math.nan, 0)
        return row[:-1] + _WORLD_ROW % (obstacle, outsider, contacts)

    def record(
        self,
        t: float,
        ids: Sequence[int] | npt.NDArray[np.integer[Any]],
        positions: npt.ArrayLike,
        velocities: npt.ArrayLike,
    ) -> None:
        """`add_trajectory` and `add_metrics` for the same agents."""
        self.add_trajectory(t, ids, positions, velocities)
        self.add_metrics(t, positions, velocities, ids=ids)

    def mark_step(
        self, t: float, index: int, how: str, name: str = "", action: object = None
    ) -> None:
        """A mission step fired at `t`: `how` is "at", "after", "condition" or "timeout".

        `action` (the step's mission action): its mission key is `"action"` ("takeoff",
        "target", "release", "speed", "swarm", "land"; `compare` aligns runs on the first
        step after takeoff by it); a target adds `"target": {agents, position or
        direction}`, a release `"release": {agents}` (trajectory.png marks the leaders
        and their targets from these), a land `"land": {agents}`."""
        entry: dict[str, object] = {"index": int(index), "time": round(float(t), 4), "how": how}
        if name:
            entry["name"] = name
        entry.update(_action_record(action))
        self._steps.append(entry)

    def _note_positions(self, ids: npt.NDArray[np.int64], positions: FloatArray) -> None:
        """Remember the latest position of each agent in `ids` (for `final_com`)."""
        if ids.shape[0] != positions.shape[0] or ids.shape[0] == 0:
            return
        if ids.shape[0] == 1:  # one pose (the ground station's record, as each arrives)
            low = top = int(ids[0])
        else:
            low, top = int(ids.min()), int(ids.max())
        if low < 0:
            return  # not an agent id: nothing to remember
        if top >= self._last_position.shape[0]:  # an id beyond the mission's: grow
            grown = np.full((top + 1, 3), np.nan)
            grown[: self._last_position.shape[0]] = self._last_position
            self._last_position = grown
            self._seen = np.concatenate([self._seen, np.zeros(top + 1 - self._seen.shape[0], bool)])
        self._last_position[ids] = positions
        self._seen[ids] = True

    @property
    def final_com(self) -> FloatArray | None:
        """Centre of mass (local ENU, m) of every agent's last known position; None if none."""
        if not self._seen.any():
            return None
        return np.asarray(self._last_position[self._seen].mean(axis=0), dtype=np.float64)

    def _note_time(self, t: float) -> None:
        if self._first_t is None:
            self._first_t = float(t)
        self._last_t = max(self._last_t, float(t))

    # ------------------------------------------------------------------ close

    @property
    def pairs_below_safety(self) -> int:
        """Distinct pairs that came closer than 3 m so far."""
        return len(self._close_pairs)

    def close(
        self, extra: Mapping[str, object] | None = None, *, plots: bool = True
    ) -> dict[str, object]:
        """Finish the CSVs, write summary.json (contract fields + `extra`) and the plots."""
        if not self._closed:
            self._trajectory.close()
            self._metrics.close()
            self._closed = True
        duration = self._last_t - (self._first_t or 0.0) if self._first_t is not None else 0.0
        summary: dict[str, object] = {
            "mission": self.mission_name,
            "agents": len(self.agent_ids),
            "duration": round(duration, 4),
            "min_dmin": round(self._min_dmin, 4) if math.isfinite(self._min_dmin) else None,
            "mean_davgmin": (
                round(self._sum_davgmin / self._count_davgmin, 4) if self._count_davgmin else None
            ),
            "pairs_below_3m": len(self._close_pairs),
            "close_pairs": [list(pair) for pair in sorted(self._close_pairs)][:100],
            "steps_fired": self._steps,
            "final_com": (  # a non-finite coordinate (a bad last pose) as null: valid JSON
                None
                if (final_com := self.final_com) is None
                else [round(c, 4) if math.isfinite(c) else None for c in final_com.tolist()]
            ),
            "version": __version__,
        }
        summary.update(extra or {})
        (self.out_dir / "summary.json").write_text(
            json.dumps(summary, indent=2, sort_keys=False) + "\n", encoding="utf-8"
        )
        if plots:
            redraw(self.out_dir)
        return summary

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._closed:
            self.close(plots=False)


def _action_record(action: object) -> dict[str, object]:
    """The summary fields of a step's action: its mission key (`action`), and what the
    pictures use (targets, releases)."""
    kinds = {
        schema.TakeoffAction: "takeoff", schema.TargetAction: "target",
        schema.ReleaseAction: "release", schema.SpeedAction: "speed",
        schema.SwarmAction: "swarm", schema.LandAction: "land",
    }
    kind = kinds.get(type(action))
    record: dict[str, object] = {} if kind is None else {"action": kind}
    return record | _action_details(action)


def _action_details(action: object) -> dict[str, object]:
    if isinstance(action, TargetAction):
        target: dict[str, object] = {"agents": list(action.agents)}
        if action.position is not None:
            target["position"] = [float(v) for v in action.position]
        if action.direction is not None:
            target["direction"] = [float(v) for v in action.direction]
        if action.here:
            target["position"] = "here"
        return {"target": target}
    if isinstance(action, ReleaseAction):
        return {"release": {"agents": list(action.agents)}}
    if isinstance(action, LandAction):  # the replay viewer shows these agents landing
        return {"land": {"agents": list(action.agents)}}
    return {}


def read_summary(run_dir: Path | str) -> JsonObject:
    """The summary.json of a run directory (as written: not checked, see `rundir.reading`)."""
    data: JsonObject = json.loads((Path(run_dir) / "summary.json").read_text(encoding="utf-8"))
    return data


__all__ = [
    "SAFETY_DISTANCE",
    "RunWriter",
    "read_summary",
]
