"""The mode of the model's kernels, chosen at import, and the decorator that applies it
(visswarm_fly/jit/__init__.py: the modes)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from typing import Literal, TypeVar, cast

from visswarm_fly.jit import MODE_VARIABLE, MODES, ahead

F = TypeVar("F", bound=Callable[..., object])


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
