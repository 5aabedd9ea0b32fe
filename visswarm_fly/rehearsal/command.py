"""`visswarm-fly rehearse MISSION [--out DIR] [--seed S] [--fault SPEC]... [--secure]`.

The mission through the whole flight stack (the agents', the ground station's and the
SITL vehicle's own code) in one process on virtual time (`rehearsal.runner`): a run
directory like a flight's, `summary.json` `"source": "rehearsal"` with each fault and each
node's reaction; the agents' logs in `agents/`, the ground station's in `ground.log`.
Exit status: the ground station's (0: flown and landed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visswarm_fly.arguments import whole


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "mission", metavar="MISSION", type=Path,
        help="a mission file (YAML), or the name of a bundled one (e.g. demo)",
    )
    parser.add_argument(
        "--out", default=None, metavar="DIR",
        help="run directory (default runs/<mission>-rehearsal, never an existing one)",
    )
    parser.add_argument("--force", action="store_true", help="overwrite the run in --out DIR")
    parser.add_argument(
        "--seed", type=whole(0, 2**32 - 1), default=None, metavar="S",
        help="the network's random draws (default: the mission's sim.seed)",
    )
    parser.add_argument(
        "--fault", action="append", default=[], metavar="SPEC",
        help="kill:ID@T, restart:ID@T, freeze:ID@T+D, link:ID@T+D, ground@T+D or "
        "partition:1,2/3,4@T+D (T, D: s of mission time; repeatable; added to the "
        "mission's own faults: list)",
    )
    parser.add_argument(
        "--secure", action="store_true",
        help="fresh keys in DIR/keys for every node; every message signed and checked as "
        "in a secured flight (replay windows, revocation list hand-out)",
    )


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.arguments import fresh_run_dir, output_dir
    from visswarm_fly.errors import InputError
    from visswarm_fly.mission.briefing import mission_warnings
    from visswarm_fly.mission.bundled import resolve_mission
    from visswarm_fly.mission.faults import parse_fault
    from visswarm_fly.mission.loader import load_mission
    from visswarm_fly.rehearsal.runner import Rehearsal
    from visswarm_fly.yaml_file import read_text

    path = resolve_mission(args.mission)
    mission = load_mission(path)
    faults = [parse_fault(spec, mission.agent_ids) for spec in mission.faults]
    for spec in args.fault:
        try:
            faults.append(parse_fault(spec, mission.agent_ids))
        except ValueError as error:
            raise InputError(f"--fault: {error}") from None
    for line in mission_warnings(mission):
        print(f"visswarm-fly rehearse: warning: {line}", file=sys.stderr, flush=True)
    if args.out is not None:
        out = output_dir(args.out, "--out", force=args.force)
    else:
        out = output_dir(fresh_run_dir(Path("runs"), mission.name, "rehearsal"), "--out")
    seed = mission.sim.seed if args.seed is None else int(args.seed)
    rehearsal = Rehearsal(mission, read_text(path), out, seed=seed, faults=tuple(faults),
                          secure=args.secure)
    summary = rehearsal.run()
    steps_fired = summary.get("steps_fired", [])
    fired = len(steps_fired) if isinstance(steps_fired, list) else 0
    print(f"{mission.name}: rehearsed, outcome {summary.get('outcome')}, "
          f"{summary.get('duration', 0):.1f} s of mission time, min d_min "
          f"{summary.get('min_dmin')} m, pairs below 3 m {summary.get('pairs_below_3m')}, "
          f"steps {fired}/{len(mission.steps)}, faults {len(faults)} -> {out}")
    exit_status = summary.get("exit_status", 1)
    return int(exit_status) if isinstance(exit_status, int) else 1
