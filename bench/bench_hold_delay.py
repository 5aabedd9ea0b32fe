"""The impaired-swarm flight in the simulator: how much a swarm holding a goal oscillates
behind a slow, lossy TCP link, without compensation, and compensated to first and second
order (`observation.fadar.extrapolate`).

    .venv/bin/python bench/bench_hold_delay.py [--seeds 5] [--out DIR]

The mission is bench/impaired_swarm.yaml, `tests/rehearsal/test_impaired_swarm.py`'s (four
agents, a shared goal 12 m north, hold 25 s, land) with the SITL stub's vehicle (0.1 s
thrust lag). The network: "clean" is the loopback's 30 ± 20 ms; "lossy" the test's relay,
250 ± 50 ms per pose and 10 % of them "lost". Over TCP (Zenoh's link) nothing is lost: a
lost segment is sent again after ~0.2 s and everything behind it waits (head-of-line
blocking). So "lossy, TCP" holds a lost pose 0.2 s more and never lets a later one arrive
first (`TcpStalls`, this benchmark's own model); "lossy, lost" is the simulator's own model
(`loss` drops it). Per run, from the step "arrived" to "land", as the test measures it: the
RMS of the agents' horizontal speeds (m/s) and the spread (standard deviation, m) of
d_avgmin in 0.25 s bins; printed per seed and as means, with the ratio to the clean
network's.
"""

from __future__ import annotations

import argparse
import csv
import math
import tempfile
from pathlib import Path

import numpy as np
import numpy.typing as npt
import yaml
from record_numbers import step_times  # bench/ itself: the script's directory

import visswarm_fly.sim.runner as sim_runner
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.mission.schema import FadarConfig
from visswarm_fly.sim.shared_positions import SharedPositions

MISSION = Path(__file__).with_name("impaired_swarm.yaml")
STALL = 0.2  # s, a retransmission (about Linux's minimum RTO)
CLEAN: dict[str, object] = {"delay": 0.03, "jitter": 0.02}
LOSSY: dict[str, object] = {"delay": 0.25, "jitter": 0.05, "loss": 0.1}
SECOND: dict[str, object] = {"extrapolate": "acceleration"}
# name: (observation.fadar, head-of-line stalls)
CASES: dict[str, tuple[dict[str, object], bool]] = {
    "clean, second order": ({**CLEAN, **SECOND}, False),
    "clean, first order": (CLEAN, False),
    "lossy, lost, second order": ({**LOSSY, **SECOND}, False),
    "lossy, TCP, not compensated": ({**LOSSY, "compensate": False}, True),
    "lossy, TCP, first order": (LOSSY, True),
    "lossy, TCP, second order": ({**LOSSY, **SECOND}, True),
}


class TcpStalls(SharedPositions):
    """The shared positions over TCP: a "lost" publication arrives STALL s later instead of
    never, and none arrives before the one published before it (per sender)."""

    def __init__(
        self,
        config: FadarConfig,
        positions: npt.NDArray[np.float64],
        velocities: npt.NDArray[np.float64],
        control_hz: float,
        peer_timeout: float,
        seed: int,
        silent_hold: float = 0.0,
        acceleration_limit: float = 3.0,
    ) -> None:
        super().__init__(config, positions, velocities, control_hz, peer_timeout, seed,
                         silent_hold, acceleration_limit)
        self._last_arrival = np.full(len(self.p), -np.inf)

    def _arrivals(self, t: float, due: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        c = self.config
        delay = c.delay + self.rng.uniform(-c.jitter, c.jitter, len(due))
        arrives = t + np.maximum(delay, 0.0)
        arrives += np.where(self.rng.random(len(due)) < c.loss, STALL, 0.0)
        arrives = np.maximum(arrives, self._last_arrival[due])  # TCP keeps order
        self._last_arrival[due] = arrives
        return arrives


def hold_figures(run: Path, t0: float, t1: float) -> tuple[float, float]:
    """RMS horizontal speed (m/s) and d_avgmin spread (m) between mission times t0 and t1."""
    speeds: list[float] = []
    bins: dict[int, list[tuple[float, float, float]]] = {}
    with open(run / "trajectory.csv") as f:
        for r in csv.DictReader(f):
            t = float(r["t"])
            if not t0 <= t <= t1:
                continue
            speeds.append(math.hypot(float(r["vx"]), float(r["vy"])))
            if abs(t / 0.25 - round(t / 0.25)) < 1e-6:
                bins.setdefault(round(t / 0.25), []).append(
                    (float(r["x"]), float(r["y"]), float(r["z"])))
    davgmin = []
    for points in bins.values():
        p = np.array(points)
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        np.fill_diagonal(d, np.inf)
        davgmin.append(float(d.min(axis=1).mean()))
    return math.sqrt(float(np.mean(np.square(speeds)))), float(np.std(davgmin))


def fly(fadar: dict[str, object], tcp: bool, seed: int, out: Path) -> tuple[float, float]:
    mission = yaml.safe_load(MISSION.read_text(encoding="utf-8"))
    mission["name"] = out.name
    mission["observation"] = {"fadar": dict(fadar)}
    mission["sim"] = {**mission.get("sim", {}), "duration": 80.0, "lag": 0.1,
                      "ground_friction": True, "seed": seed}
    out.mkdir(parents=True, exist_ok=True)
    (out / "mission.yaml").write_text(yaml.safe_dump(mission, sort_keys=False), encoding="utf-8")
    sim_runner.SharedPositions = TcpStalls if tcp else SharedPositions  # type: ignore[misc]
    try:
        summary = sim_runner.Simulation(load_mission(out / "mission.yaml"), out / "run",
                                        plots=False).run().summary
    finally:
        sim_runner.SharedPositions = SharedPositions  # type: ignore[misc]
    fired = step_times(summary)
    return hold_figures(out / "run", fired["arrived"], fired["land"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-hold-delay-"))
    means: dict[str, tuple[float, float]] = {}
    for name, (fadar, tcp) in CASES.items():
        runs = [fly(fadar, tcp, seed, out / f"{name.replace(', ', '-').replace(' ', '_')}-{seed}")
                for seed in range(args.seeds)]
        means[name] = (float(np.mean([r[0] for r in runs])), float(np.mean([r[1] for r in runs])))
        per_seed = ", ".join(f"{rms:.3f}/{spread:.3f}" for rms, spread in runs)
        print(f"{name}: RMS/spread per seed {per_seed}", flush=True)
    rms0, spread0 = means["clean, second order"]
    print("\n| network, compensation | RMS speed (m/s) | d_avgmin spread (m) |")
    print("|---|---|---|")
    for name, (rms, spread) in means.items():
        ratios = f"{rms:.3f} ({rms / rms0:.2f}×) | {spread:.3f} ({spread / spread0:.2f}×)"
        print(f"| {name} | {ratios} |")


if __name__ == "__main__":
    main()
