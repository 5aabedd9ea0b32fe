"""`python -m visswarm_fly.build_kernels`: compile the onboard agent's kernels ahead of time.

Steps, under numba's JIT, agent 1 of every bundled mission through each path of the
agent's step (`exercise`: `agent.swarm_step.SwarmStep`, the plain controller or the world
controller with the mission's obstacles and outsiders), collects every compiled function
those steps called from Python with the argument types they used, and compiles them from the
same source with `numba.pycc` into `visswarm_fly/jit/_kernels` (+ `_kernels.json`: names,
types, the digest of the model's source). `make` runs it after the install; an agent started
with `VISSWARM_FLY_KERNELS=auto` (its default) or `ahead` then runs without numba
(visswarm_fly/jit/__init__.py). Prints what it compiled and the CPU time it took.
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import TYPE_CHECKING

import numpy as np

from visswarm_fly.jit import MODE_VARIABLE
from visswarm_fly.jit.ahead import ArgumentType

if TYPE_CHECKING:
    from visswarm_fly.mission.schema import Mission


def _argument_type(numba_type: object) -> ArgumentType:
    from numba.core import types

    if isinstance(numba_type, types.Array):
        return ArgumentType(str(numba_type.dtype), numba_type.ndim,
                            contiguous=numba_type.layout == "C", readonly=not numba_type.mutable)
    if isinstance(numba_type, types.Boolean):
        return ArgumentType("bool")
    if isinstance(numba_type, (types.Integer, types.Float)):
        return ArgumentType(str(numba_type))
    raise SystemExit(f"build_kernels: argument type {numba_type} cannot be checked")


def exercise(mission: Mission, seed: int = 0) -> list[bytes]:
    """Steps of `mission`'s agent 1 through every path the agent's step takes; the bytes of
    each world acceleration (the build's warm-up, and what the tests compare between modes).

    A follower, a leader with a target, one with a direction goal and one holding a speed;
    0, 1, 7 and 24 neighbours around it (6 m spread); at the mission's origin and 10 km
    away (with a world: obstacles in view, then none); with a world, no outsider, then two.
    """
    from visswarm_fly.agent.swarm_step import SwarmStep
    from visswarm_fly.core.obstacles import TrafficState

    rng = np.random.default_rng(seed)
    step = SwarmStep(mission, 1, seed=seed)
    step.start()
    roles = (step.release, lambda: step.set_target((8.0, -4.0, 10.0)),
             lambda: step.set_direction((0.6, 0.8, 0.0)), lambda: step.set_speed(True, 1.5))
    accelerations: list[bytes] = []
    for role in roles:
        role()
        for count in (0, 1, 7, 24):
            for origin in ((0.0, 0.0, 10.0), (1e4, 1e4, 10.0)):
                here = np.array(origin) + rng.normal(0.0, 0.5, 3)
                outsiders = int(rng.integers(0, 3))
                step.set_outsiders(TrafficState(
                    np.arange(outsiders, dtype=np.int64), np.arange(outsiders, dtype=np.int64),
                    here + rng.normal(0.0, 8.0, (outsiders, 3)), np.full(outsiders, 0.5)))
                accel = step.step(here, rng.normal(0.0, 1.0, 3), float(rng.uniform(-3, 3)),
                                  here + rng.normal(0.0, 6.0, (count, 3)), 1.0 / 30.0)
                accelerations.append(accel.tobytes())
    return accelerations


def bundled_missions() -> list[Mission]:
    """Every shipped mission (`mission/*.yaml`, or the installed package's copies)."""
    from visswarm_fly.mission.bundled import bundled_dir
    from visswarm_fly.mission.loader import load_mission

    folder = bundled_dir()
    paths = sorted(folder.glob("*.yaml")) if folder is not None else []
    if not paths:
        raise SystemExit(f"build_kernels: no bundled mission files ({folder})")
    return [load_mission(path) for path in paths]


def main() -> int:
    os.environ[MODE_VARIABLE] = "jit"
    from numba.core.registry import CPUDispatcher
    from numba.core.types import Literal
    from numba.pycc import CC

    from visswarm_fly.jit import ahead
    from visswarm_fly.jit.compiler import MODE

    if MODE != "jit":
        raise SystemExit("build_kernels: the kernels must be imported under numba's JIT")
    start = time.process_time()
    missions = bundled_missions()
    for mission in missions:
        exercise(mission)
    compiler = CC(ahead.EXTENSION)
    compiler.output_dir = str(ahead.HERE)
    compiler.target_cpu = "host"
    functions: dict[str, list[dict[str, object]]] = {}
    for module_name, module in sorted(sys.modules.items()):
        if not module_name.startswith("visswarm_fly.") or module is None:
            continue
        for attribute, value in sorted(vars(module).items()):
            if not isinstance(value, CPUDispatcher) or value.__module__ != module_name:
                continue
            name = ahead.qualified_name(value.py_func)
            plain = [signature for signature in value.nopython_signatures
                     if not any(isinstance(t, Literal) for t in signature.args)]
            for number, signature in enumerate(plain):
                export = f"{module_name.replace('.', '_')}__{attribute}__{number}"
                compiler.export(export, signature)(value.py_func)
                args = [_argument_type(t).as_json() for t in signature.args]
                functions.setdefault(name, []).append({"export": export, "args": args})
    if not functions:
        raise SystemExit("build_kernels: the warm-up called no compiled function")
    ahead.MANIFEST.unlink(missing_ok=True)
    compiler.compile()
    manifest = {"digest": ahead.build_digest(), "functions": functions}
    ahead.MANIFEST.write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"build_kernels: {sum(map(len, functions.values()))} signatures of "
          f"{len(functions)} functions (warm-up: {len(missions)} missions) -> "
          f"{ahead.HERE / ahead.EXTENSION}*.so in {time.process_time() - start:.1f} CPU s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
