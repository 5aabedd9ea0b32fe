"""A synthetic large run directory written with the real RunWriter (the 1000-agent size
check: a real 1000-agent simulation of 120 s takes tens of minutes on a CI machine).

Agents start on a 10 x 10 x 10 lattice 6 m apart (1000 agents) and fly a flock's path: a
common velocity that turns slowly, each agent wobbling by up to 1.5 m about its place
(smooth sinusoids of its own phase), recorded at `rate` Hz like a flight's poses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from visswarm_fly.rundir.writer import RunWriter


def write_large_run(
    out: Path, agents: int = 1000, seconds: float = 120.0, rate: float = 10.0
) -> Path:
    side = round(agents ** (1 / 3))
    ids = list(range(1, agents + 1))
    k = np.arange(agents)
    lattice = np.column_stack([k % side, (k // side) % side, k // (side * side)]) * 6.0
    lattice[:, 2] += 10.0
    rng = np.random.default_rng(0)
    phase = rng.uniform(0, 2 * np.pi, (agents, 3))
    omega = rng.uniform(0.2, 0.6, (agents, 3))
    writer = RunWriter(out, "large-synthetic", ids)
    steps = int(seconds * rate) + 1
    for n in range(steps):
        t = n / rate
        heading = 0.02 * t
        drift = 3.0 * np.array([np.sin(heading) / 0.02, (1 - np.cos(heading)) / 0.02, 0.0])
        velocity_common = 3.0 * np.array([np.cos(heading), np.sin(heading), 0.0])
        wobble = 1.5 * np.sin(omega * t + phase)
        positions = lattice + drift + wobble
        velocities = velocity_common + 1.5 * omega * np.cos(omega * t + phase)
        writer.add_trajectory(t, ids, positions, velocities)
        if n % max(1, int(rate / 2)) == 0:  # metrics at 2 Hz: the k-d tree of 1000 agents
            writer.add_metrics(t, positions, velocities)
    writer.mark_step(0.0, 0, "at", "go", None)
    writer.close(plots=False)
    return out
