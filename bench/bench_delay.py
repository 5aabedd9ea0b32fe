"""The simulator's shared positions: d_min and oscillation against delay, without latency
compensation and with it to first (`extrapolate: velocity`) and second order
(`extrapolate: acceleration`, the default) (`observation.fadar`, sim/shared_positions.py).

    .venv/bin/python bench/bench_delay.py [--mission shared-goal] [--duration 60]
        [--delays 0,0.1,0.2,0.3,0.4,0.5] [--jitter 0.05] [--loss 0.1] [--out DIR]

Flies the mission once per delay and compensation setting (one seed: `off`, `velocity`,
`acceleration`) and prints, per run,
the smallest d_min (m), the spread of d_avgmin (its standard deviation over the second
half of the run, m: how much the swarm breathes) and the pairs that came closer than 3 m;
writes `delay.csv` and `delay.png` into `--out` (default: a temporary directory).
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
from pathlib import Path
from typing import TypedDict

import numpy as np
from record_numbers import number_at  # bench/ itself: the script's directory

from visswarm_fly.json_value import JsonValue
from visswarm_fly.mission.bundled import resolve_mission
from visswarm_fly.mission.loader import parse_mission
from visswarm_fly.sim.runner import Simulation
from visswarm_fly.yaml_file import parse_yaml, read_text

COMPENSATIONS = ("off", "velocity", "acceleration")  # observation.fadar compensate/extrapolate
LABELS = {"off": "not compensated", "velocity": "compensated, first order",
          "acceleration": "compensated, second order"}


class Figures(TypedDict):
    """One run's figures: min d_min (m), d_avgmin's spread over the second half (m), the
    pairs that came closer than 3 m."""

    min_dmin: float
    davgmin_spread: float
    pairs_below_3m: float


class Row(Figures):
    """A row of delay.csv: the network's delay (s, "ideal": no network) and compensation."""

    delay: float | str
    compensate: str


def fly(
    data: JsonValue, out: Path, duration: float, fadar: dict[str, object] | None
) -> Figures:
    mission_data = json.loads(json.dumps(data))
    mission_data.setdefault("sim", {})["duration"] = duration
    if fadar is not None:
        mission_data.setdefault("observation", {})["fadar"] = fadar
    outcome = Simulation(parse_mission(mission_data, "bench.yaml"), out, plots=False).run()
    metrics = np.genfromtxt(out / "metrics.csv", delimiter=",", names=True)
    late = metrics["t"] > duration / 2
    return {
        "min_dmin": number_at(outcome.summary, "min_dmin"),
        "davgmin_spread": float(np.nanstd(metrics["davgmin"][late])),
        "pairs_below_3m": number_at(outcome.summary, "pairs_below_3m"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default="shared-goal")
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--delays", default="0,0.1,0.2,0.3,0.4,0.5")
    parser.add_argument("--jitter", type=float, default=0.05)
    parser.add_argument("--loss", type=float, default=0.1)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    path = resolve_mission(args.mission)
    data = parse_yaml(read_text(path), str(path))
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-delay-"))
    out.mkdir(parents=True, exist_ok=True)
    rows: list[Row] = [
        {"delay": "ideal", "compensate": "", **fly(data, out / "ideal", args.duration, None)}
    ]
    print(f"ideal: {rows[0]}", flush=True)
    for delay in (float(d) for d in args.delays.split(",")):
        for compensate in COMPENSATIONS:
            fadar: dict[str, object] = {"delay": delay, "jitter": args.jitter, "loss": args.loss,
                     "compensate": compensate != "off"}
            if compensate != "off":
                fadar["extrapolate"] = compensate
            name = f"d{delay:g}-{compensate}"
            row: Row = {"delay": delay, "compensate": compensate,
                   **fly(data, out / name, args.duration, fadar)}
            rows.append(row)
            print(row, flush=True)
    with open(out / "delay.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for compensate, style in zip(COMPENSATIONS, ("o--", "s:", "^-"), strict=True):
        sel = [r for r in rows[1:] if r["compensate"] == compensate]
        label = LABELS[compensate]
        ax1.plot([r["delay"] for r in sel], [r["min_dmin"] for r in sel], style, label=label)
        ax2.plot([r["delay"] for r in sel], [r["davgmin_spread"] for r in sel], style, label=label)
    ax1.axhline(3.0, color="red", lw=0.8, label="3 m safety distance")
    ax1.axhline(rows[0]["min_dmin"], color="grey", lw=0.8, ls=":", label="ideal")
    ax2.axhline(rows[0]["davgmin_spread"], color="grey", lw=0.8, ls=":", label="ideal")
    ax1.set(xlabel="delay (s)", ylabel="min d_min (m)")
    ax2.set(xlabel="delay (s)", ylabel="spread of d_avgmin (m)")
    for ax in (ax1, ax2):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{args.mission}: shared positions {args.jitter:g} s jitter, "
                 f"{args.loss:.0%} loss, {args.duration:g} s")
    fig.tight_layout()
    fig.savefig(out / "delay.png", dpi=100)
    print(f"wrote {out / 'delay.csv'} and {out / 'delay.png'}")


if __name__ == "__main__":
    main()
