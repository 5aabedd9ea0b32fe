"""How often the parity bounds (tests/parity/bounds.py) fail a run that flies what was
rehearsed: the demo rehearsed over many seeds, each seed in turn taken as the candidate
against random draws of `len(SEEDS)` others (and against the fixed `SEEDS`); flights'
`summary.json` files given on the command line are checked the same way.

    python -m tests.parity.calibrate --seeds 45 --out DIR [FLIGHT_SUMMARY...]

Prints each figure's spread over the seeds and the share of draws that fail, by reason.
"""

from __future__ import annotations

import argparse
import json
import random
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tests.parity import missions
from tests.parity.bounds import SEEDS, assert_parity, fired
from tests.rehearsal.test_parity import rehearse


def _rehearse(out: Path, seed: int) -> dict[str, Any]:
    return rehearse(missions.demo(), out / f"rehearsal-{seed}", seed)


def failures(candidates: list[dict[str, Any]], seeds: list[dict[str, Any]],
             draws: int, rng: random.Random) -> Counter[str]:
    """Reasons the bounds gave over `draws` random (candidate, references) pairs; the
    candidate is never among its references when both come from `seeds`."""
    reasons: Counter[str] = Counter()
    for _ in range(draws):
        candidate = rng.choice(candidates)
        others = [s for s in seeds if s is not candidate]
        try:
            assert_parity("candidate", candidate, rng.sample(others, len(SEEDS)))
        except AssertionError as failed:
            reasons[str(failed).split(":")[0][:24]] += 1
    return reasons


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=45)
    parser.add_argument("--draws", type=int, default=20000)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("flights", nargs="*", type=Path)
    args = parser.parse_args()
    with ProcessPoolExecutor(2) as pool:
        runs = list(pool.map(_rehearse, [args.out] * args.seeds, range(args.seeds)))
    flights = [json.loads(p.read_text()) for p in args.flights]
    for name, group in (("seeds", runs), ("flights", flights)):
        if group:
            times = [[t for _, _, t in fired(r)] for r in group]
            print(f"{name} ({len(group)}): last step {min(t[-1] for t in times):.1f}-"
                  f"{max(t[-1] for t in times):.1f} s, min d_min "
                  f"{min(r['min_dmin'] for r in group):.2f}-{max(r['min_dmin'] for r in group):.2f}"
                  f" m, mean d_avgmin {min(r['mean_davgmin'] for r in group):.2f}-"
                  f"{max(r['mean_davgmin'] for r in group):.2f} m")
    rng = random.Random(0)
    for name, group in (("a seed", runs), ("a flight", flights)):
        if group:
            reasons = failures(group, runs, args.draws, rng)
            print(f"{name} against {len(SEEDS)} random others: {sum(reasons.values())} of "
                  f"{args.draws} fail {dict(reasons)}")
            fixed = [r for r in runs[: len(SEEDS)]]
            bad = 0
            for run in group[len(SEEDS):] if group is runs else group:
                try:
                    assert_parity("candidate", run, fixed)
                except AssertionError:
                    bad += 1
            print(f"{name} against the fixed seeds {SEEDS}: {bad} fail")


if __name__ == "__main__":
    main()
