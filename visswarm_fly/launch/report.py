"""What every check of a launched flight looks at once it has ended: exit codes, tracebacks
in any log, the closest pair, each vehicle's state read from the SITL itself."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from visswarm_fly.json_value import JsonObject
from visswarm_fly.launch.ground_tool import VehicleState


@dataclass
class FlightReport:
    """What every fault test checks, gathered after the flight."""

    exit_codes: dict[str, int | None]
    tracebacks: dict[str, str]  # log name -> the first traceback's tail
    closest_pair: float  # m, over trajectory.csv and the observer's poses
    pairs_below_3m: list[tuple[int, int]]
    vehicles: dict[int, VehicleState | None]  # by agent id
    summary: JsonObject | None  # the run's summary.json (None: none written)
    logs: Path

    def assert_safe(self, expected_exit: dict[str, int | None] | None = None,
                    ignore: tuple[str, ...] = ()) -> None:
        """No traceback, exit codes as expected (default 0; `ignore`: not checked), no pair
        < 3 m, every vehicle down and disarmed."""
        assert not self.tracebacks, f"tracebacks in {self.logs}: {self.tracebacks}"
        codes = {n: c for n, c in self.exit_codes.items() if n not in ignore}
        expected = {name: 0 for name in codes} | (expected_exit or {})
        assert codes == expected, f"exit codes (see {self.logs})"
        assert not self.pairs_below_3m, (self.pairs_below_3m, self.closest_pair)
        for agent_id, state in self.vehicles.items():
            assert state is not None, f"vehicle {agent_id}: no telemetry at the end"
            assert state.landed and not state.armed, f"vehicle {agent_id} at the end: {state}"


def trajectory_rows(path: Path) -> list[tuple[float, int, float, float, float]]:
    """(t s, id, x, y, z m ENU) of a run directory's trajectory.csv ([] if none)."""
    if not path.exists():
        return []
    with open(path) as f:
        return [(float(r["t"]), int(float(r["id"])), float(r["x"]), float(r["y"]), float(r["z"]))
                for r in csv.DictReader(f)]


def closest_pairs(rows: list[tuple[float, int, float, float, float]],
                  window: float = 0.3) -> tuple[float, list[tuple[int, int]]]:
    """Closest distance between agents whose poses (t, id, x, y, z) are at most `window` s
    apart, and the pairs that came closer than 3 m."""
    latest: dict[int, tuple[float, np.ndarray]] = {}
    closest, below = float("inf"), set()
    for t, agent_id, x, y, z in sorted(rows):
        here = np.array([x, y, z])
        latest[agent_id] = (t, here)
        for other, (t_other, there) in latest.items():
            if other != agent_id and t - t_other <= window:
                d = float(np.linalg.norm(here - there))
                closest = min(closest, d)
                if d < 3.0:
                    below.add((min(agent_id, other), max(agent_id, other)))
    return closest, sorted(below)


def traceback_of(log: Path) -> str | None:
    """The first traceback of `log` (None: no traceback). No traceback is tolerated."""
    text = log.read_text(errors="replace")
    marker = "Traceback (most recent call last):"
    if marker not in text:
        return None
    return marker + text.split(marker, 1)[1][:1500]
