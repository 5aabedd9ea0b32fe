"""How the model's kernels run: numba's JIT, or the same functions compiled ahead of time.

Every compiled function of the model is decorated with `jit.compiler.njit` (not numba's),
and loops over agents use its `prange`. The mode is read once, when `jit.compiler` is first
imported, from the environment variable `VISSWARM_FLY_KERNELS` (`MODE_VARIABLE`; importing
this package itself chooses nothing):

- `jit` (the default): numba compiles each function on first use, from its on-disk cache;
  `njit` and `prange` are numba's own. The simulator, the rehearsal and the sweeps run so.
- `ahead`: the functions the onboard agent calls come from the extension module that
  `python -m visswarm_fly.build_kernels` compiled from the same source with `numba.pycc`
  (`make` builds it). numba and llvmlite are never imported: the agent's resident memory
  and start-up lose their largest part. A missing or stale build (the model's source, numpy
  or Python changed since) is an error; a call whose arguments differ in type from the
  compiled signature raises `TypeError` (nothing unchecked reaches native code).
- `auto`: `ahead` when the build is there and current, else `jit` with one line on stderr
  saying why. `visswarm-fly agent` runs so unless the variable says otherwise.

In `ahead` mode a decorated function that was not compiled ahead of time runs as the
plain Python it is written in (numba's subset is Python); each one says so once on stderr,
and `ahead.python_calls()` counts such calls (the agent's step makes none: tested).
"""

MODE_VARIABLE = "VISSWARM_FLY_KERNELS"
MODES = ("jit", "ahead", "auto")
