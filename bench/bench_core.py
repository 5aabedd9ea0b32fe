"""Core kernel benchmark: one agent's full control step vs the direct reference.

    .venv/bin/python bench/bench_core.py

Scene: the centre agent of a 5×5 planar grid at 6 m spacing (24 neighbours),
181×360 pixels, default controller (spherical, S_rep 80, S_att 2.7) and observation.
Prints medians of single calls (so other processes' noise falls out; the calls take
turns in short slices so a burst of load hits all figures alike), in microseconds:

- agent step: `SwarmController.step` for N = 1 (the onboard agent's whole control step:
  world -> local, view filter, render + react, L -> W, augmented controller, clamp);
- the same step for all 25 agents at once (the simulator's form), per agent;
- the step's two parts alone: its compiled vision part (`swarm_controller.see_and_react`:
  world -> local, view filter, render + react, L -> W) and `AugmentedController.step`;
- the fused observation + visual kernel alone, render_observation alone,
  visual_acceleration alone;
- the fused kernel for many neighbours: all 100 agents of a 10×10 grid at 6 m with the
  simulator's start jitter (0.2 m, seeded; 99 neighbours each, bench_sim's 100-agent
  scene), one thread
  (`kernels.accelerations_serial`), per agent;
- the reference (visswarm_fly/core/reference.py: every pixel against every neighbour in numpy,
  then the direct sums) on the same input, and the ratio reference / agent step.
Benchmarks print; no test asserts wall-clock time.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from visswarm_fly.core import kernels, render_observation, visual_acceleration
from visswarm_fly.core.frames import world_to_local
from visswarm_fly.core.params import ControllerConfig, ObservationConfig
from visswarm_fly.core.reference import reference_acceleration, reference_render
from visswarm_fly.core.swarm_controller import SwarmController, see_and_react
from visswarm_fly.core.visual import response_code, visual_accelerations_batch

SPACING = 6.0
RESOLUTION = (181, 360)
HEADING = 0.3  # rad: any heading, so the world -> local rotation is not the identity


def medians_us(
    calls: dict[str, Callable[[], object]], seconds: float, rounds: int = 8
) -> dict[str, tuple[float, float]]:
    """(median, quietest slice's median) wall time of single calls (µs) of each call, over
    about `seconds` each.

    The calls take turns in `rounds` short slices (after a warm-up), so a burst of other
    processes' work on the shared cores lands on all figures alike, not on one of them.
    The median is over all calls; the quietest slice's median (the lowest of the slices'
    medians) shows what the code costs when the other processes leave the cores alone.
    """
    samples: dict[str, list[list[float]]] = {name: [] for name in calls}
    for call in calls.values():
        for _ in range(3):
            call()
    for _ in range(rounds):
        for name, call in calls.items():
            slice_samples: list[float] = []
            deadline = time.perf_counter() + seconds / rounds
            while time.perf_counter() < deadline:
                start = time.perf_counter_ns()
                call()
                slice_samples.append((time.perf_counter_ns() - start) / 1000.0)
            samples[name].append(slice_samples)
    return {
        name: (
            statistics.median([x for part in slices for x in part]),
            min(statistics.median(part) for part in slices),
        )
        for name, slices in samples.items()
    }


def grid(side: int = 5) -> np.ndarray:
    """(side², 3) world positions: a side×side grid at 6 m in the plane z = 10 m, centred,
    id order x first."""
    xs = (np.arange(side) - (side - 1) / 2) * SPACING
    return np.array([[x, y, 10.0] for y in xs for x in xs])


def machine() -> str:
    import numba

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}, numba {numba.__version__} "
        f"({numba.get_num_threads()} threads)"
    )


def main() -> int:
    positions = grid()
    centre = 12
    others = np.delete(positions, centre, axis=0)
    controller, observation = ControllerConfig(), ObservationConfig()
    rng = np.random.default_rng(0)
    dt = 1 / 30

    agent = SwarmController(controller, observation, 1, 5.0, rng)
    agent.set_target(None, [60.0, 0.0, 10.0])  # a leader: the target PID runs too
    own_p, own_v, own_psi = positions[centre : centre + 1], np.zeros((1, 3)), np.array([HEADING])
    starts_one = np.array([0, len(others)], dtype=np.int64)

    def agent_step() -> object:
        return agent.step(own_p, own_v, own_psi, others, starts_one, dt)

    seen, seen_counts, a_vis = np.empty_like(others), np.empty(1, dtype=np.int64), np.zeros((1, 3))
    images, lits = agent._scratch

    def vision_part() -> object:
        return see_and_react(
            0, 1, others, starts_one, own_p, own_psi, np.zeros((0, 3)), seen, seen_counts,
            a_vis, *agent._vision_args, images, lits,
        )

    def augmented_part() -> object:
        return agent.augmented.step(a_vis, own_p, own_v, dt, rng)

    swarm = SwarmController(controller, observation, 25, 5.0, rng)
    neighbour_rows = np.concatenate([np.delete(positions, i, axis=0) for i in range(25)])
    starts_all = np.arange(26, dtype=np.int64) * 24
    all_v, all_psi = np.zeros((25, 3)), np.full(25, HEADING)

    def swarm_step() -> object:
        return swarm.step(positions, all_v, all_psi, neighbour_rows, starts_all, dt)

    offsets = np.ascontiguousarray(world_to_local(others, positions[centre], HEADING))
    radius, (s_rep, s_att) = observation.radius, (controller.s_rep, controller.s_att)

    def fused() -> object:
        return visual_accelerations_batch(
            offsets, starts_one, radius, RESOLUTION, s_rep, s_att, controller.response
        )

    big = grid(10) + np.random.default_rng(1).normal(0.0, 0.2, (100, 3))
    big_offsets = np.concatenate([np.delete(big, i, axis=0) - big[i] for i in range(100)])
    big_starts = np.arange(101, dtype=np.int64) * 99
    big_out = np.empty((100, 3))
    images, lits = kernels.SCRATCH.get(*RESOLUTION, 1)
    tables = kernels.pixel_tables(*RESOLUTION)
    code = response_code(controller.response)

    def many() -> object:
        return kernels.accelerations_serial(
            big_offsets, big_starts, radius, *tables, s_rep, s_att, code, images, lits, big_out
        )

    image = render_observation(offsets, radius, RESOLUTION)

    def reference() -> object:
        return reference_acceleration(reference_render(offsets, radius, RESOLUTION), s_rep, s_att)

    # The fast result must be the reference's before any timing means anything.
    np.testing.assert_array_equal(image, reference_render(offsets, radius, RESOLUTION))
    fast_a = visual_accelerations_batch(
        offsets, starts_one, radius, RESOLUTION, s_rep, s_att, controller.response
    )[0]
    np.testing.assert_allclose(fast_a, np.asarray(reference()), rtol=1e-9, atol=1e-12)

    print("visswarm-fly core benchmark: centre agent of a 5x5 grid at 6 m, 24 neighbours, 181x360")
    print(f"machine: {machine()}")
    t = medians_us(
        {
            "agent": agent_step,
            "swarm": swarm_step,
            "vision": vision_part,
            "augmented": augmented_part,
            "fused": fused,
            "render": lambda: render_observation(offsets, radius, RESOLUTION),
            "react": lambda: visual_acceleration(image, s_rep, s_att),
            "many": many,
        },
        seconds=2.5,
    )
    t["swarm"] = (t["swarm"][0] / 25, t["swarm"][1] / 25)
    t["many"] = (t["many"][0] / 100, t["many"][1] / 100)
    t |= medians_us({"reference": reference}, seconds=3.0, rounds=1)
    labels = {
        "agent": "agent step, N=1 (SwarmController.step: observation + augmented control)",
        "vision": "  its vision part (see_and_react: frames, view filter, render + react)",
        "augmented": "  its augmented controller (AugmentedController.step)",
        "swarm": "agent step in a 25-agent batch (simulator form), per agent",
        "fused": "fused observation + visual kernel (visual_accelerations_batch, N=1)",
        "render": "render_observation alone",
        "react": "visual_acceleration alone (whole-image scan)",
        "many": "fused kernel, 99 neighbours (10x10 grid, jitter, serial), per agent",
        "reference": "reference render + acceleration (visswarm_fly/core/reference.py)",
    }
    print(f"  {'(us)':<74} {'median':>10} {'quietest':>10}")
    for name, label in labels.items():
        print(f"  {label:<74} {t[name][0]:>10.1f} {t[name][1]:>10.1f}")
    ref = t["reference"][0]
    print(f"  ratio reference / agent step N=1: {ref / t['agent'][0]:>8.0f}x")
    print(f"  ratio reference / agent step in the batch: {ref / t['swarm'][0]:>8.0f}x")
    print(f"  ratio reference / fused kernel: {ref / t['fused'][0]:>8.0f}x")
    print("targets: agent step <= 25 us, >= 500x the reference")
    return 0


if __name__ == "__main__":
    sys.exit(main())
