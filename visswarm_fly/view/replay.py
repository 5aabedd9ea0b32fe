"""A run directory as a replay: every agent's position on one regular time grid.

`load_replay(run_dir, rate)` reads trajectory.csv, metrics.csv and summary.json (through
`rundir.reading`, which rejects a corrupted file with one line) and resamples:

- positions: each agent's path linearly interpolated at t0 + k/rate (s, local ENU m);
  nan before the agent's first row (not yet seen), its last position after its last row
  (a flight's agent that landed and went quiet stays where it was seen last). At a grid
  time that is a row's time (the simulator writes every control step, 30 Hz) the value is
  that row's, to the CSV's 0.1 mm;
- violations: every pair of agents closer than the safety distance (3 m, centre to
  centre, the simulator's own `SAFETY_DISTANCE`) at a grid time;
- metrics: t, d_min, d_avgmin, polarization, speed, thinned to at most MAX_METRIC_ROWS
  rows (d_min keeps the minimum of the rows it stands for: a dip is never thinned away).

Timeline facts (roles, states, steps) come from `view.timeline`.

The world (`run_world`): the mission's `world` (obstacles, and outsiders' paths) from the run
directory's mission.yaml (a rehearsal's, a demo's or a flight's; a simulator's run has
none: `--mission FILE` names it), and each outsider's place on the grid
(`outsider_positions`: its path at each frame's mission time, as `core.obstacles.traffic_at`
has it; nan where it is not in the world).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from visswarm_fly.errors import InputError
from visswarm_fly.json_value import JsonObject
from visswarm_fly.mission.bundled import resolve_mission
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS
from visswarm_fly.rundir.reading import read_summary, read_table
from visswarm_fly.rundir.writer import SAFETY_DISTANCE
from visswarm_fly.view import timeline

if TYPE_CHECKING:  # not imported at run time: core.obstacles compiles kernels (numba)
    from visswarm_fly.core.obstacles import Traffic, World

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

DEFAULT_RATE = 10.0  # Hz of the replay's time grid
DEFAULT_RADIUS = 0.5  # m, the mission file's default swarm.radius
MAX_SAMPLES = 30_000_000  # agent positions on the grid (~720 MB as float64); beyond: refused
MAX_METRIC_ROWS = 4000
METRIC_NAMES = ("dmin", "davgmin", "polarization", "speed")


@dataclass(frozen=True)
class Replay:
    """One run on a regular grid. `positions[k, i]` is agent `ids[i]` at `t0 + k * dt`."""

    title: str
    source: str  # "sim" or "flight"
    radius: float  # m, sphere radius drawn for every agent
    ids: tuple[int, ...]
    t0: float  # s
    dt: float  # s between frames
    positions: FloatArray  # (frames, agents, 3), m, local ENU; nan: not seen yet
    violations: IntArray  # (k, 3): frame, agent index a < agent index b, closer than safety
    metrics: FloatArray  # (rows, 5): t s, d_min m, d_avgmin m, polarization, speed m/s
    roles: tuple[timeline.Change, ...]
    states: tuple[timeline.Change, ...]
    steps: tuple[timeline.StepMark, ...]
    safety: float = SAFETY_DISTANCE  # m
    world: World | None = None  # the mission's obstacles and outsiders (m, W; mission time)

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def t_end(self) -> float:
        return self.t0 + (self.frames - 1) * self.dt

    @property
    def outsiders(self) -> FloatArray:
        """(frames, outsiders, 3) m, W: each outsider at each frame, nan when absent."""
        traffic = () if self.world is None else self.world.traffic
        return outsider_positions(traffic, self.t0 + np.arange(self.frames) * self.dt)

    def frame_of(self, t: float) -> int:
        """The grid frame nearest to time `t` (s), clamped to the run."""
        return int(min(max(round((t - self.t0) / self.dt), 0), self.frames - 1))


def _radius(summary: JsonObject, radius: float | None) -> float:
    if radius is not None:
        return radius
    value = summary.get("radius")
    if isinstance(value, int | float) and not isinstance(value, bool) and value > 0:
        return float(value)
    return DEFAULT_RADIUS


def resample(rows: FloatArray, rate: float) -> tuple[tuple[int, ...], float, FloatArray]:
    """(ids, t0, positions (frames, agents, 3)) of trajectory rows `t,id,x,y,z,...` on a
    grid of `rate` Hz from the first row's time to the last's. Rows whose position is not
    finite are left out (a bad pose is not a place the agent was)."""
    rows = rows[np.isfinite(rows[:, 2:5]).all(axis=1)]
    if not len(rows):
        raise InputError("trajectory.csv: no rows with a finite position: nothing to replay")
    rows = rows[np.lexsort((rows[:, 0], rows[:, 1]))]  # by id, then time
    ids_f, firsts = np.unique(rows[:, 1], return_index=True)
    t0, t1 = float(rows[:, 0].min()), float(rows[:, 0].max())
    frames = math.floor((t1 - t0) * rate + 1e-6) + 1
    if frames * len(ids_f) > MAX_SAMPLES:
        raise InputError(
            f"trajectory.csv: {len(ids_f)} agents x {frames} frames at {rate:g} Hz is more than "
            f"{MAX_SAMPLES} positions: give a lower --rate"
        )
    grid = t0 + np.arange(frames) / rate
    out = np.full((frames, len(ids_f), 3), np.nan)
    bounds = [*firsts.tolist(), len(rows)]
    for i in range(len(ids_f)):
        path = rows[bounds[i] : bounds[i + 1]]
        seen = grid >= path[0, 0] - 1e-9
        for axis in range(3):
            out[seen, i, axis] = np.interp(grid[seen], path[:, 0], path[:, 2 + axis])
    return tuple(int(i) for i in ids_f), t0, out


def close_pairs(positions: FloatArray, within: float) -> IntArray:
    """(k, 3) rows frame, a, b (agent indices, a < b) of every pair closer than `within` m."""
    from scipy.spatial import cKDTree

    found: list[IntArray] = []
    for frame in range(positions.shape[0]):
        present = np.flatnonzero(np.isfinite(positions[frame, :, 0]))
        if len(present) < 2:
            continue
        pairs = cKDTree(positions[frame, present]).query_pairs(
            np.nextafter(within, 0.0), output_type="ndarray"
        )
        if len(pairs):
            ab = np.sort(present[pairs], axis=1)
            found.append(np.column_stack([np.full(len(ab), frame), ab]))
    if not found:
        return np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(found).astype(np.int64)


def thin_metrics(table: FloatArray, limit: int = MAX_METRIC_ROWS) -> FloatArray:
    """t, d_min, d_avgmin, polarization, speed of metrics rows, at most `limit` rows: each
    kept row stands for a run of `ceil(rows/limit)` rows, its d_min their minimum."""
    columns = [METRICS_COLUMNS.index(c) for c in ("t", *METRIC_NAMES)]
    m = table[:, columns]
    every = max(1, math.ceil(len(m) / limit))
    if every == 1:
        return m
    starts = np.arange(0, len(m), every)
    out = m[starts].copy()
    dmin = np.where(np.isnan(m[:, 1]), np.inf, m[:, 1])
    lowest = np.minimum.reduceat(dmin, starts)
    out[:, 1] = np.where(np.isinf(lowest), np.nan, lowest)
    return out


def outsider_positions(traffic: tuple[Traffic, ...], times: FloatArray) -> FloatArray:
    """(len(times), len(traffic), 3) m, W: each outsider at each mission time (s), linear
    along its path from its first time to its last (a path of one point: from its time on),
    nan when it is not in the world (`Traffic.position`, vectorised)."""
    out = np.full((len(times), len(traffic), 3), np.nan)
    for k, outsider in enumerate(traffic):
        path = np.array(outsider.path, dtype=np.float64).reshape(-1, 4)
        if not len(path):
            continue
        last = np.inf if len(path) == 1 else path[-1, 0]
        present = (times >= path[0, 0]) & (times <= last)
        for axis in range(3):
            out[present, k, axis] = np.interp(times[present], path[:, 0], path[:, 1 + axis])
    return out


def run_world(run_dir: Path, mission: Path | None = None) -> tuple[World | None, str | None]:
    """(world, warning) of a run: `mission`'s (InputError when it does not load), else
    RUN_DIR/mission.yaml's when there is one (one that does not load: no world, and a
    warning line saying why); None without a world."""
    if mission is not None:
        try:
            return load_mission(resolve_mission(mission)).world, None
        except InputError as error:
            raise InputError(f"--mission: {error}") from None
    path = Path(run_dir) / "mission.yaml"
    if not path.is_file():
        return None, None
    try:
        return load_mission(path).world, None
    except InputError as error:
        return None, f"{error} (the world is not drawn)"


def _check_outsider_samples(world: World | None, frames: int, rate: float) -> None:
    count = 0 if world is None else len(world.traffic)
    if frames * count > MAX_SAMPLES:
        raise InputError(f"world.traffic: {count} outsiders x {frames} frames at {rate:g} Hz is "
                         f"more than {MAX_SAMPLES} positions: give a lower --rate")


def load_replay(
    run_dir: Path,
    rate: float = DEFAULT_RATE,
    radius: float | None = None,
    world: World | None = None,
) -> Replay:
    """The replay of `run_dir` at `rate` Hz (InputError for a missing or corrupted file),
    with `world` (`run_world`) drawn in it."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: not a directory (a run directory of sim, demo, mission run)")
    for name in ("trajectory.csv", "metrics.csv"):
        if not (run_dir / name).is_file():
            raise InputError(f"{run_dir}: {name}: missing (not a run directory?)")
    if not (math.isfinite(rate) and 0.0 < rate <= 1000.0):
        raise InputError(f"--rate: must be a number of Hz in (0, 1000], got {rate}")
    if radius is not None and not (math.isfinite(radius) and 0.0 < radius <= 100.0):
        raise InputError(f"--radius: must be a number of metres in (0, 100], got {radius}")
    summary = read_summary(run_dir)
    rows = read_table(run_dir / "trajectory.csv", TRAJECTORY_COLUMNS)
    try:
        ids, t0, positions = resample(rows, rate)
    except InputError as error:
        raise InputError(f"{run_dir / 'trajectory.csv'}: {str(error).split(': ', 1)[1]}") from None
    metrics = thin_metrics(read_table(run_dir / "metrics.csv", METRICS_COLUMNS))
    _check_outsider_samples(world, positions.shape[0], rate)
    return Replay(
        title=str(summary.get("mission") or run_dir.name),
        source=str(summary.get("source") or "sim"),
        radius=_radius(summary, radius),
        ids=ids,
        t0=t0,
        dt=1.0 / rate,
        positions=positions,
        violations=close_pairs(positions, SAFETY_DISTANCE),
        metrics=metrics,
        roles=tuple(timeline.role_changes(summary, ids)),
        states=tuple(timeline.state_changes(summary, ids)),
        steps=tuple(timeline.step_marks(summary)),
        world=world,
    )


__all__ = [
    "DEFAULT_RATE", "Replay", "close_pairs", "load_replay", "outsider_positions", "resample",
    "run_world", "thin_metrics",
]
