"""The figures of one run: its summary.json fields, and the derived ones a sweep collects.

Derived figures (from the run directory's CSVs and summary):

- `groups`: connected components of the "sees" graph at the last recorded instant of
  trajectory.csv: agent i sees j when their centres are within i's `observation.range`
  (every agent sees every other without a range; occlusion and blind spots are ignored),
  two agents are in one group when either sees the other, directly or through others.
- `torn_apart`: 1 when `groups` > 1, else 0 (its mean over seeds: the torn-apart fraction).
- `collided`: 1 when summary `pairs_below_3m` > 0, else 0.
- `time_to_target` (s): the last target position given (summary `steps_fired`), and the
  time from its step firing until the centre of mass (metrics.csv) first comes within
  the mission's first `until.com_within` (DEFAULT_WITHIN without one) of it; empty when
  no position target fired or the swarm never got there.
- `centre_dmin` (m): at the last instant, the smallest distance from an agent of the
  central quarter (the quarter of the agents closest to their centre of mass, at least
  one) to any other agent: where a big swarm without a range limit squeezes.
- `oscillation` (m): the standard deviation of `davgmin` (metrics.csv) over the second half
  of the run: how much the swarm still breathes after it settled.

Summary fields: numbers, booleans and text as they are; `final_com` as `final_com_x/_y/_z`;
any other list (close_pairs, steps_fired, refused) as its length.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.mission.schema import Mission, Until
from visswarm_fly.rundir.fired_steps import fired_steps, step_time

FloatArray = npt.NDArray[np.float64]

DEFAULT_WITHIN = 2.0  # m, time_to_target's radius when no step has until.com_within
DERIVED = ("torn_apart", "groups", "collided", "centre_dmin", "time_to_target", "oscillation")
SUMMARY_FIELDS = (
    "mission", "agents", "duration", "min_dmin", "mean_davgmin", "pairs_below_3m",
    "close_pairs", "steps_fired", "final_com_x", "final_com_y", "final_com_z", "version",
    "end", "interrupted", "seed", "physics_hz", "control_hz", "wall_events", "steps_total",
    "sim_time", "wall_time", "real_time_factor", "refused",
)
# What sweep.png draws when the sweep file has no `collect`.
PLOTTED_BY_DEFAULT = (
    "torn_apart", "groups", "collided", "min_dmin", "centre_dmin", "time_to_target",
    "oscillation",
)
# The only figures that differ between two runs of the same mission and seed.
WALL_CLOCK = ("wall_time", "real_time_factor")


def check_figure_name(source: str, name: str) -> None:
    """InputError `SOURCE: collect: ...` unless `name` is a figure a run can give."""
    if name not in DERIVED and name not in SUMMARY_FIELDS:
        known = ", ".join((*DERIVED, *SUMMARY_FIELDS))
        raise InputError(f"{source}: collect: unknown figure {quoted(name)} (known: {known})")


def summary_figures(summary: JsonObject) -> dict[str, JsonValue]:
    """summary.json flattened to one value a column."""
    figures: dict[str, JsonValue] = {}
    for key, value in summary.items():
        if key == "final_com":
            for axis, v in zip(
                "xyz", value if isinstance(value, list) else [None] * 3, strict=False
            ):
                figures[f"final_com_{axis}"] = v
        elif isinstance(value, list | dict):
            figures[key] = len(value)
        else:
            figures[key] = value
    return figures


def sees_groups(positions: FloatArray, ranges: FloatArray) -> int:
    """Connected components of the "sees" graph: (n, 3) positions m, (n,) ranges m (inf:
    unlimited); an edge when either agent has the other within its range."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = positions.shape[0]
    if n == 0:
        return 0
    if np.isinf(ranges).all():
        return 1
    if np.isfinite(ranges).all():  # a k-d tree: ~n·k pairs, not n²
        pairs = cKDTree(positions).query_pairs(float(ranges.max()), output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
        d = np.linalg.norm(positions[i] - positions[j], axis=1)
        keep = (d <= ranges[i]) | (d <= ranges[j])
        i, j = i[keep], j[keep]
    else:  # some see all, some are limited: every pair
        distance = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=2)
        i, j = np.nonzero(distance <= ranges[:, None])
    graph = coo_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    count, _ = connected_components(graph, directed=False)
    return int(count)


def centre_dmin(positions: FloatArray) -> float | None:
    """The central quarter's smallest distance to another agent (m); None below 2 agents."""
    from scipy.spatial import cKDTree

    n = positions.shape[0]
    if n < 2:
        return None
    from_centre = np.linalg.norm(positions - positions.mean(axis=0), axis=1)
    central = np.argsort(from_centre, kind="stable")[: max(1, n // 4)]
    distance, _ = cKDTree(positions).query(positions[central], k=2)
    return round(float(distance[:, 1].min()), 4)


def last_positions(table: FloatArray) -> FloatArray:
    """(ids, xyz) of the last instant of trajectory rows (t, id, x, y, z, ...), by id."""
    if table.shape[0] == 0:
        return np.zeros((0, 4))
    last = table[table[:, 0] == table[-1, 0]]
    return last[np.argsort(last[:, 1])][:, 1:5]


def time_to_target(
    t: FloatArray, com: FloatArray, target: FloatArray, given: float, within: float
) -> float | None:
    """Seconds from `given` until |com - target| <= within first (None: never)."""
    after = t >= given - 1e-9
    close = np.linalg.norm(com - target[None, :], axis=1) <= within
    hits = np.flatnonzero(after & close)
    return None if hits.size == 0 else round(float(t[hits[0]] - given), 4)


def oscillation(t: FloatArray, davgmin: FloatArray) -> float | None:
    """Standard deviation (m) of davgmin over the second half of the run."""
    if t.size == 0:
        return None
    half = davgmin[(t >= t[0] + (t[-1] - t[0]) / 2.0) & np.isfinite(davgmin)]
    return round(float(np.std(half)), 4) if half.size else None


def last_position_target(summary: JsonObject) -> tuple[FloatArray, float] | None:
    """The last fired step's target position and its firing time (s), if any fired."""
    found = None
    for step in fired_steps(summary):
        target = step.get("target")
        position = target.get("position") if isinstance(target, dict) else None
        if isinstance(position, list):
            found = (np.array(position, dtype=np.float64), step_time(step))
    return found


def arrival_radius(mission: Mission) -> float:
    """The first `until.com_within` of the mission's steps, else DEFAULT_WITHIN (m)."""
    for step in mission.steps:
        if isinstance(step.trigger, Until) and step.trigger.com_within is not None:
            return float(step.trigger.com_within)
    return DEFAULT_WITHIN


def _whole(value: JsonValue) -> int:
    """A summary count as a whole number (missing or null: 0); a list or a mapping there
    (a hand-edited summary) is a TypeError."""
    value = value or 0
    if isinstance(value, list | dict):
        raise TypeError(f"not a number: {quoted(value)}")
    return int(value)


def run_figures(run_dir: Path, mission: Mission) -> dict[str, JsonValue]:
    """Every figure of a finished run directory (summary fields, then the derived ones)."""
    from visswarm_fly.rundir.layout import METRICS_COLUMNS, TRAJECTORY_COLUMNS
    from visswarm_fly.rundir.reading import read_summary, read_table

    summary = read_summary(run_dir)
    figures = summary_figures(summary)
    ids_xyz = last_positions(read_table(run_dir / "trajectory.csv", TRAJECTORY_COLUMNS))
    reach = {
        agent: (mission.observation_for(agent).range or math.inf) for agent in mission.agent_ids
    }
    ranges = np.array([reach.get(int(i), math.inf) for i in ids_xyz[:, 0]], dtype=np.float64)
    groups = sees_groups(ids_xyz[:, 1:4], ranges)
    metrics = read_table(run_dir / "metrics.csv", METRICS_COLUMNS)
    t = metrics[:, 0]
    target = last_position_target(summary)
    arrival = None
    if target is not None:
        arrival = time_to_target(t, metrics[:, 8:11], target[0], target[1], arrival_radius(mission))
    figures.update(
        torn_apart=int(groups > 1),
        groups=groups,
        collided=int(_whole(summary.get("pairs_below_3m")) > 0),
        centre_dmin=centre_dmin(ids_xyz[:, 1:4]),
        time_to_target=arrival,
        oscillation=oscillation(t, metrics[:, 2]),
    )
    return figures


__all__ = [
    "DERIVED", "PLOTTED_BY_DEFAULT", "WALL_CLOCK", "centre_dmin", "check_figure_name",
    "oscillation",
    "run_figures", "sees_groups", "summary_figures", "time_to_target",
]
