"""`visswarm-fly sim MISSION [--out DIR] [--agents N] [--duration S] [--seed K]`.

MISSION is a file, or the name of a mission shipped with the package (`mission.bundled`).

Runs a mission in the fast simulator (no MAVLink, no network) and writes the run directory
of contracts.md. A progress bar on a terminal; one summary line at the end (always: it says
where the run went); exit 0, or 130 after Ctrl-C (what was simulated is still written).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "mission", metavar="MISSION", type=Path,
        help="a mission file (YAML), or the name of a bundled one (e.g. shared-goal)",
    )  # fmt: skip
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR",
        help="run directory (default runs/<mission>-<time>)",
    )
    parser.add_argument(
        "--agents", type=int, default=None, metavar="N",
        help="fly N agents instead (a grid start is re-gridded with the same spacing and centre)",
    )  # fmt: skip
    parser.add_argument(
        "--duration", type=float, default=None, metavar="S", help="simulated seconds"
    )
    parser.add_argument("--seed", type=int, default=None, metavar="K", help="random seed")


def _summary_line(summary: dict[str, object], out: Path) -> str:
    min_dmin = summary.get("min_dmin")
    closest = f"{min_dmin:.2f} m" if isinstance(min_dmin, float | int) else "-"
    fired = len(summary.get("steps_fired", []))  # type: ignore[arg-type]
    return (
        f"{summary['mission']}: {summary['agents']} agents, {summary['sim_time']:.1f} s simulated "
        f"({summary['real_time_factor']}x real time), min d_min {closest}, "
        f"pairs below 3 m {summary['pairs_below_3m']}, steps {fired}/{summary['steps_total']}"
        f"{' (interrupted)' if summary.get('interrupted') else ''} -> {out}"
    )


def run(args: argparse.Namespace) -> int:
    import yaml

    from visswarm_fly.errors import InputError
    from visswarm_fly.mission.bundled import resolve_mission
    from visswarm_fly.mission.loader import load_mission, replace_sim
    from visswarm_fly.sim.agent_count import with_agent_count
    from visswarm_fly.sim.progress import ProgressBar
    from visswarm_fly.sim.runner import Simulation

    path = resolve_mission(args.mission)
    mission = load_mission(path)
    source = mission.source
    changes: dict[str, object] = {}
    if args.duration is not None:
        if not args.duration > 0:
            raise InputError(f"{source}: --duration: must be > 0, got {args.duration}")
        changes["duration"] = float(args.duration)
    if args.seed is not None:
        if args.seed < 0:
            raise InputError(f"{source}: --seed: must be >= 0, got {args.seed}")
        changes["seed"] = int(args.seed)
    if changes:
        mission = replace_sim(mission, **changes)
    if args.agents is not None:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
        mission = with_agent_count(mission, int(args.agents), raw["swarm"]["start"])
    out: Path = args.out or Path("runs") / f"{mission.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: --out: exists and is not a directory")

    bar = ProgressBar(mission.name)
    outcome = Simulation(mission, out).run(progress=bar if bar.enabled else None)
    bar.finish()
    print(_summary_line(outcome.summary, out), flush=True)
    return 130 if outcome.interrupted else 0
