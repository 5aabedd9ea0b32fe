"""`visswarm-fly check MISSION`: what a mission will do, read before it flies.

MISSION is a file, or the name of a mission shipped with the package. The mission is
validated as `sim` validates it (a bad file: one line naming file, field and problem,
exit 2); then the briefing (`mission.briefing`) goes to stdout: the agents, who leads and
who follows at mission time 0, each step's trigger and what it does to whom, the limits in
force, with a world what is in it and how each class is answered
(`mission.briefing_world`), and the warnings (also printed, on stderr, by `sim` and
`mission run` before they start). Exit 0 whether or not there are warnings.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from visswarm_fly.mission.briefing import brief
from visswarm_fly.mission.bundled import resolve_mission
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.mission.physical import check_start, jittered_starts


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "mission", metavar="MISSION", type=Path,
        help="a mission file (YAML), or the name of a bundled one (e.g. demo)",
    )
    parser.epilog = (
        "Warnings (exit status 0): a step that reaches no one; a release of agents that have "
        "no target; a target below the ground or outside the geofence, the walls or the "
        "altitude band (the agents refuse it); a step the agents refuse because their swarm "
        "is off; a trigger that cannot fire before sim.duration; a step after every agent "
        "has landed; a large swarm without observation.range (its cost grows with the "
        "square of the agents). With a world: an agent starting within 2 m of an "
        "obstacle's surface; a target inside an obstacle or within the swarm's extent of "
        "one; an outsider with a swarm agent's id, or present only after sim.duration; a "
        "note when part of an outsider's path lies outside the geofence."
    )


def run(args: argparse.Namespace) -> int:
    mission = load_mission(resolve_mission(args.mission))
    if mission.swarm.jitter > 0.0:  # the starts as the simulator draws them, checked as it does
        check_start(mission, jittered_starts(mission, np.random.default_rng(mission.sim.seed)))
    briefing = brief(mission)
    print("\n".join(briefing.lines))
    if briefing.warnings:
        print(f"warnings ({len(briefing.warnings)}):")
        print("\n".join(f"  {w}" for w in briefing.warnings))
    else:
        print("warnings: none")
    return 0
