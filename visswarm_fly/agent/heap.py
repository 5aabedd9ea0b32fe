"""The agent process's heap before it flies: what start-up made stays out of the garbage
collector's full passes.

CPython's cyclic collector stops every thread of the process (it holds the GIL) for a full
pass over every tracked object. An agent's start-up heap is large (numba, numpy, MAVSDK,
Zenoh, cryptography: ~85 000 objects, ~45 ms of CPU a full pass on a 2-vCPU EPYC VM, more on
a companion computer's core or a busy one), and the agents of one swarm, started together
and fed the same messages, reach a full pass at nearly the same moment: on a busy machine
all of them stall past the 0.2 s `stall_timeout` at once, and their watchdogs hold them.
Frozen (gc.freeze) after start-up, that heap is never scanned again; a
full pass then covers only what the flight itself made.
"""

from __future__ import annotations

import gc


def freeze_heap() -> None:
    """Collect what start-up left behind, then move every object alive now into the
    collector's permanent generation (never scanned, never freed by the collector: objects
    freed by their reference count still go). For a process that flies one agent."""
    gc.collect()
    gc.freeze()


def keep_heap() -> None:
    """Nothing: for a process that runs many agents and many flights one after the other (a
    rehearsal, on virtual time, where a pause costs no time), whose frozen garbage would
    never be collected."""


__all__ = ["freeze_heap", "keep_heap"]
