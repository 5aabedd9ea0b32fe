"""Where and why a soak's pairs came closer than 3 m: one line per close episode.

    .venv/bin/python bench/soak_close_pairs.py SOAK_DIR [--below 3.0]

Reads `SOAK_DIR/flight/run/trajectory.csv` (mission time, ENU m), the agents' run logs
(`SOAK_DIR/flight/logs/agent-K/*.jsonl`: the lifecycle state of each event, unix time) and
`SOAK_DIR/soak.json` (the faults, s since the swarm was on: within a second or two of
mission time). An episode is one pair below `--below` m, closer than 2 s to its previous
sample below. Prints its start, length, the closest distance with both altitudes, each
agent's state (and its last reason) then, and the last fault injected before it.
"""

from __future__ import annotations

import argparse
import json
import sys
from bisect import bisect_right
from pathlib import Path
from typing import TypedDict

from record_numbers import number_at  # bench/ itself: the script's directory

from visswarm_fly.json_value import JsonObject
from visswarm_fly.launch.report import trajectory_rows


class StateLog:
    """An agent's lifecycle states over unix time, from its run logs (restarts included)."""

    def __init__(self, log_dir: Path) -> None:
        rows: list[tuple[float, str, str]] = []
        for path in sorted(log_dir.glob("*.jsonl")):
            for line in path.read_text(errors="replace").splitlines():
                try:
                    event: JsonObject = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if "state" in event:
                    reason = str(event.get("reason", "")) if event["event"] in (
                        "failsafe", "safety", "watchdog") else ""
                    rows.append((number_at(event, "t"), str(event["state"]), reason))
                elif event.get("event") in ("start", "stop"):
                    rows.append((number_at(event, "t"), f"<{event['event']}>", ""))
        rows.sort()
        self.times = [r[0] for r in rows]
        self.rows = rows

    def at(self, unix: float) -> str:
        i = bisect_right(self.times, unix)
        if i == 0:
            return "?"
        state = self.rows[i - 1][1]
        reasons = [r for _, s, r in self.rows[:i] if r]
        return state + (f" ({reasons[-1][:60]})" if reasons and state != "swarm" else "")


def mission_start(logs: Path) -> float:
    """Unix time of mission t 0: the first accepted target (mission t 5 s) minus 5 s."""
    firsts = []
    for path in logs.glob("agent-*/*.jsonl"):
        for line in path.read_text(errors="replace").splitlines():
            if '"kind":"target"' in line:
                firsts.append(float(json.loads(line)["t"]))
                break
    return min(firsts) - 5.0


class Episode(TypedDict):
    """A pair's time below the distance: its ids, first and last sample (s, mission time),
    closest distance (m), when that was (s) and both altitudes then (m, the pair's order)."""

    pair: tuple[int, int]
    start: float
    end: float
    d: float
    t_min: float
    z: tuple[float, float]


def episodes(rows: list[tuple[float, int, float, float, float]], below: float,
             window: float = 0.3) -> list[Episode]:
    latest: dict[int, tuple[float, tuple[float, float, float]]] = {}
    open_: dict[tuple[int, int], Episode] = {}
    done: list[Episode] = []
    for t, k, x, y, z in sorted(rows):
        latest[k] = (t, (x, y, z))
        for j, (tj, (xj, yj, zj)) in latest.items():
            if j == k or t - tj > window:
                continue
            d = ((x - xj) ** 2 + (y - yj) ** 2 + (z - zj) ** 2) ** 0.5
            if d >= below:
                continue
            pair = (min(j, k), max(j, k))
            zs = {k: z, j: zj}
            ep = open_.get(pair)
            if ep is None or t - ep["end"] > 2.0:
                if ep is not None:
                    done.append(ep)
                ep = open_[pair] = {"pair": pair, "start": t, "end": t, "d": d, "t_min": t,
                                    "z": (zs[pair[0]], zs[pair[1]])}
            ep["end"] = t
            if d < ep["d"]:
                ep.update({"d": d, "t_min": t, "z": (zs[pair[0]], zs[pair[1]])})
    return sorted(done + list(open_.values()), key=lambda e: e["start"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("soak_dir", type=Path)
    parser.add_argument("--below", type=float, default=3.0)
    args = parser.parse_args()
    flight = args.soak_dir / "flight"
    rows = trajectory_rows(flight / "run" / "trajectory.csv")
    t0 = mission_start(flight / "logs")
    states = {k: StateLog(flight / "logs" / f"agent-{k}") for k in {r[1] for r in rows}}
    soak = args.soak_dir / "soak.json"
    faults = json.loads(soak.read_text())["faults"] if soak.exists() else []
    found = episodes(rows, args.below)
    print(f"{len(found)} episodes below {args.below} m, "
          f"{len({e['pair'] for e in found})} distinct pairs")
    for e in found:
        a, b = e["pair"]
        unix = t0 + e["t_min"]
        before = [f for f in faults if f["t"] <= e["start"]]
        fault = (f"last fault {before[-1]['kind']} on {before[-1]['agent']} at "
                 f"{before[-1]['t']:.0f} s" if before else "no fault yet")
        print(f"t {e['start']:7.1f} s +{e['end'] - e['start']:4.1f} s  {a:>2}-{b:<2} "
              f"{e['d']:.2f} m  z {e['z'][0]:4.1f}/{e['z'][1]:4.1f} m  "
              f"{a}: {states[a].at(unix)}; {b}: {states[b].at(unix)}; {fault}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
