"""The agent's start-up heap is frozen out of the collector's full passes before it flies
(agent/heap.py); a rehearsal, many agents in one process, leaves its heap alone
(tests/rehearsal/test_rehearse.py)."""

from __future__ import annotations

import subprocess
import sys

from visswarm_fly.agent.heap import freeze_heap
from visswarm_fly.agent.options import AgentPorts

PROBE = """
import gc
import visswarm_fly.agent.agent  # the agent's start-up imports
from visswarm_fly.agent.heap import freeze_heap
before = len(gc.get_objects())
freeze_heap()
print(before, gc.get_freeze_count(), len(gc.get_objects()))
"""


def test_a_flying_agent_freezes_its_start_up_heap() -> None:
    assert AgentPorts().settle_heap is freeze_heap
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          timeout=120, check=True)
    before, frozen, after = (int(x) for x in done.stdout.split())
    assert before > 20_000 and frozen > 20_000, done.stdout  # the imports' objects, frozen
    assert after < before // 20, done.stdout  # what a full pass still scans: almost nothing
