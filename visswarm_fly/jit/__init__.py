"""How the model's kernels run: numba's JIT, or the same functions compiled ahead of time.

Every compiled function of the model is decorated with this package's `njit` (not numba's),
and loops over agents use its `prange`. The mode is read once, at import, from the
environment variable `VISSWARM_FLY_KERNELS`:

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

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from typing import Literal, TypeVar, cast

from visswarm_fly.jit import ahead

F = TypeVar("F", bound=Callable[..., object])

MODE_VARIABLE = "VISSWARM_FLY_KERNELS"
MODES = ("jit", "ahead", "auto")


def _requested() -> str:
    value = os.environ.get(MODE_VARIABLE, "jit").strip().lower() or "jit"
    if value not in MODES:
        raise ValueError(f"{MODE_VARIABLE}={value!r}: must be one of {', '.join(MODES)}")
    return value


REQUESTED = _requested()
COMPILED: ahead.CompiledKernels | None = (
    None if REQUESTED == "jit" else ahead.load(required=REQUESTED == "ahead"))
MODE = "jit" if COMPILED is None else "ahead"


if COMPILED is None:
    import numba
    from numba.core import config as numba_config

    # Numba's own `workqueue` thread pool for the parallel batch, unless the user chose a
    # layer: with OpenMP (libgomp) threads spin-wait at every barrier, and on a machine whose
    # cores are busy with other work a 25-agent batch took 50x longer than serially; workqueue
    # threads sleep instead. Must be set before the first parallel call.
    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba_config.THREADING_LAYER = "workqueue"  # type: ignore[attr-defined]  # set at runtime
    prange: Callable[..., Iterable[int]] = numba.prange
else:
    prange = range


def njit(*, cache: bool = False, parallel: bool = False,
         inline: Literal["never", "always"] = "never") -> Callable[[F], F]:
    """numba's `njit` with these options in `jit` mode; in `ahead` mode the compiled entry
    point of the decorated function (or the function itself when it was not compiled)."""
    compiled = COMPILED
    if compiled is None:
        return cast(Callable[[F], F], numba.njit(cache=cache, parallel=parallel, inline=inline))

    def decorate(function: F) -> F:
        return compiled.entry(function)

    return decorate


def thread_count() -> int:
    """Worker threads a parallel kernel splits its agents over: numba's current count in
    `jit` mode, 1 in `ahead` mode (nothing runs in parallel there)."""
    if COMPILED is not None:
        return 1
    return int(numba.get_num_threads())
