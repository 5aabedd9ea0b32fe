"""`visswarm-fly sim MISSION [--out DIR] [--force] [--agents N] [--duration S] [--seed K]`.

MISSION is a file, or the name of a mission shipped with the package (`mission.bundled`).

Runs a mission in the fast simulator (no MAVLink, no network) and writes the run directory
(docs/simulator.md). A progress bar on a terminal; one summary line at the end (always: it says
where the run went); exit 0, or 130 after Ctrl-C (what was simulated is still written).
A run that broke the 3 m safety distance adds one warning line (count, closest pair) on
stderr; the exit status stays 0. `--out` of an existing run is refused unless `--force`.
The mission's estimated memory and time are checked before anything runs, and the
warnings of `visswarm-fly check` go to stderr before it starts.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

from visswarm_fly.arguments import number, whole
from visswarm_fly.mission.fields import MAX_AGENTS

MAX_DURATION_S = 1e6  # sim.duration's bound in the mission file too


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = (
        "Refused (exit 2): starts closer than two radii, below the ground, outside the walls "
        "or the geofence, checked on the starts as flown (after swarm.start.jitter, drawn "
        "with the seed; the jitter is at most 100 m); a run estimated beyond 4 GiB or 6 h. "
        "Warned of before it runs (stderr): what `visswarm-fly check` warns of, among them "
        "more than 500 agents without observation.range (a cost quadratic in the agents)."
    )
    parser.add_argument(
        "mission", metavar="MISSION", type=Path,
        help="a mission file (YAML), or the name of a bundled one (e.g. shared-goal)",
    )
    parser.add_argument(
        "--out", type=str, default=None, metavar="DIR",
        help="run directory (default runs/<mission>-<time>, never an existing one)",
    )
    parser.add_argument(
        "--force", action="store_true", help="overwrite the run already in --out DIR"
    )
    parser.add_argument(
        "--agents", type=whole(1, MAX_AGENTS), default=None, metavar="N",
        help="fly N agents instead (a grid start is re-gridded with the same spacing and centre)",
    )
    parser.add_argument(
        "--duration", type=number(None, MAX_DURATION_S, above=0.0, unit=" s"), default=None,
        metavar="S", help="simulated seconds",
    )
    parser.add_argument(
        "--seed", type=whole(0, 2**32 - 1), default=None, metavar="K", help="random seed"
    )


def _summary_line(summary: dict[str, object], out: Path) -> str:
    min_dmin = summary.get("min_dmin")
    closest = f"{min_dmin:.2f} m" if isinstance(min_dmin, float | int) else "-"
    fired = len(summary.get("steps_fired", []))  # type: ignore[arg-type]
    world = ""
    if "contacts" in summary:  # a mission with a world
        near = [
            f"closest {kind} {value:.2f} m"
            for kind in ("obstacle", "outsider")
            if isinstance(value := summary.get(f"closest_{kind}"), float | int)
        ]
        world = f", contacts {summary['contacts']}" + "".join(f", {n}" for n in near)
    return (
        f"{summary['mission']}: {summary['agents']} agents, {summary['sim_time']:.1f} s simulated "
        f"({summary['real_time_factor']}x real time), min d_min {closest}, "
        f"pairs below 3 m {summary['pairs_below_3m']}{world}, "
        f"steps {fired}/{summary['steps_total']}"
        f"{' (interrupted)' if summary.get('interrupted') else ''} -> {out}"
    )


def safety_warning(summary: dict[str, object], run_dir: Path) -> str | None:
    """One warning line when pairs came closer than 3 m (None when none did)."""
    from visswarm_fly.rundir.reading import closest_pair
    from visswarm_fly.rundir.writer import SAFETY_DISTANCE

    count = summary.get("pairs_below_3m")
    if not isinstance(count, int) or count <= 0:
        return None
    worst = closest_pair(run_dir, SAFETY_DISTANCE)
    where = ""
    if worst is not None:
        (a, b), distance, t = worst
        where = f"; closest: agents {a} and {b}, {distance:.2f} m at t = {t:.1f} s"
    return (
        f"warning: {count} pair(s) of agents came closer than the 3 m safety distance"
        f"{where}: this mission is not safe to fly"
    )


def refusal_warnings(summary: dict[str, object]) -> list[str]:
    """One warning line per refused request of a step (or of the start): which agents'
    lifecycles refused it and why, the reason flight's agents would give."""
    refused = summary.get("refused")
    if not isinstance(refused, list):
        return []
    groups: dict[tuple[object, ...], list[str]] = {}
    for r in refused:
        key = (r["t"], r["step"], r["name"], r["kind"], r["reason"])
        groups.setdefault(key, []).append(str(r["agent"]))
    lines = []
    for (t, step, name, kind, reason), agents in groups.items():
        which = "the start" if step is None else f"step {step}"
        lines.append(
            f"warning: t = {t:.1f} s, {which} ({name}): {kind} refused by agent(s) "
            f"{', '.join(agents)}: {reason} (flight refuses it too)"
        )
    return lines


def run(args: argparse.Namespace) -> int:
    # Start-up allocates about a million long-lived objects (numba, numpy, the mission):
    # collecting while they are made finds nothing, and once made they are frozen out of
    # every later collection (~0.1 s of start-up; docs/performance.md).
    gc.disable()
    try:
        return _run(args)
    finally:
        gc.enable()


def _run(args: argparse.Namespace) -> int:
    from visswarm_fly.arguments import fresh_run_dir, output_dir
    from visswarm_fly.mission.briefing import mission_warnings
    from visswarm_fly.mission.bundled import resolve_mission
    from visswarm_fly.mission.cost import check_cost
    from visswarm_fly.mission.loader import SimChanges, load_mission, replace_sim
    from visswarm_fly.sim.agent_count import with_agent_count
    from visswarm_fly.sim.progress import ProgressBar
    from visswarm_fly.sim.runner import Simulation
    from visswarm_fly.yaml_file import load_yaml

    path = resolve_mission(args.mission)
    mission = load_mission(path)
    changes: SimChanges = {}
    if args.duration is not None:
        changes["duration"] = float(args.duration)
    if args.seed is not None:
        changes["seed"] = int(args.seed)
    if changes:
        mission = replace_sim(mission, **changes)
    if args.agents is not None:
        raw = load_yaml(path)  # valid: load_mission read the same file
        swarm = raw.get("swarm") if isinstance(raw, dict) else None
        start = swarm.get("start") if isinstance(swarm, dict) else None
        mission = with_agent_count(mission, int(args.agents), start)
    check_cost(mission)
    for line in mission_warnings(mission):  # what `visswarm-fly check` warns of
        print(f"visswarm-fly sim: warning: {line}", file=sys.stderr, flush=True)
    if args.out is not None:
        out = output_dir(args.out, "--out", force=args.force)
    else:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        out = output_dir(fresh_run_dir(Path("runs"), mission.name, stamp), "--out")

    bar = ProgressBar(mission.name)
    simulation = Simulation(mission, out)
    gc.freeze()
    gc.enable()
    outcome = simulation.run(progress=bar if bar.enabled else None)
    bar.finish()
    print(_summary_line(outcome.summary, out), flush=True)
    warning = safety_warning(outcome.summary, out)
    if warning:
        print(f"visswarm-fly sim: {warning}", file=sys.stderr, flush=True)
    for line in refusal_warnings(outcome.summary):
        print(f"visswarm-fly sim: {line}", file=sys.stderr, flush=True)
    return 130 if outcome.interrupted else 0
