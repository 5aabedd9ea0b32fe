"""A tiny sweep for the tests: 4 agents, 4 s, 2 keys × 2 values × 2 seeds = 8 runs.

Weak attraction with a short range tears the square apart; the target 2 m away is reached
by some runs within the 1.0 m of the step's `until.com_within`.
"""

from __future__ import annotations

from pathlib import Path

BASE = """\
name: tiny
swarm:
  agents: 4
  start:
    grid: {shape: [2, 2, 1], spacing: 6.0, center: [0.0, 0.0, 20.0]}
    jitter: 0.2
observation:
  range: 7.0
  resolution: [45, 90]
controller:
  response: spherical
  s_att: 2.7
  target: {kp: 1.0, ki: 0.0, kd: 0.9, max: 2.0}
sim:
  duration: 4.0
steps:
  - at: 0.0
    name: go
    target: {agents: all, position: [2.0, 0.0, 20.0]}
  - until: {com_within: 1.0, timeout: 100.0}
    name: arrived
    release: {agents: all}
"""

SWEEP = """\
mission: base.yaml
vary:
  controller.s_att: [1.0, 8.0]
  observation.range: [7.0, 30.0]
seeds: {count: 2, root: 11}
"""


def write_tiny(folder: Path, sweep: str = SWEEP) -> Path:
    """base.yaml and sweep.yaml in `folder`; the sweep file's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.yaml").write_text(BASE, encoding="utf-8")
    path = folder / "sweep.yaml"
    path.write_text(sweep, encoding="utf-8")
    return path
