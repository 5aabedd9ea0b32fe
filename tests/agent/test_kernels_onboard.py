"""A real agent process runs its model step on the kernels compiled ahead of time.

`visswarm-fly agent` picks `VISSWARM_FLY_KERNELS=auto` unless told otherwise: with the
build that `make` makes, numba and llvmlite are never loaded into it (its memory map shows
no part of them) and it says nothing about falling back. It has run its step by the time it
reports `idle` (the start's warm-up steps the controller: agent/swarm_step.py); then it
takes off, swarms and lands on them; its run log's `start` says `kernels: ahead`. The
compiled step equals the JIT step bit for bit: tests/jit/test_ahead_of_time.py.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.agent.harness import (
    AgentProcess,
    GroundLink,
    agents_running,
    free_block,
    land,
    log_events,
    swarm_on,
    take_off,
    write_mission,
)
from visswarm_fly.sitl import Fleet

pytestmark = pytest.mark.timeout(120)


def _mapped_files(pid: int) -> set[str]:
    with open(f"/proc/{pid}/maps", encoding="utf-8") as maps:
        return {line.split()[-1] for line in maps if len(line.split()) >= 6}


@pytest.mark.integration
def test_the_agent_flies_on_the_compiled_kernels_without_numba(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("VISSWARM_FLY_KERNELS", raising=False)
    mav, zen = free_block(48), free_block(4)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav):
        ground = GroundLink(zen, 1)
        agent = AgentProcess(1, mav, zen, 1, mission, tmp_path)
        try:
            with agents_running([agent]):
                ground.wait_for(1, lambda s: s.state == "idle", 40.0, "idle status")
                mapped = _mapped_files(agent.proc.pid)
                assert any("libcmavsdk" in path for path in mapped), "premise: maps readable"
                assert any(os.path.basename(path).startswith("_kernels") for path in mapped)
                assert not [p for p in mapped if "llvmlite" in p or "/numba/" in p], mapped
                take_off(ground, 1)
                swarm_on(ground, 1)
                land(ground, 1)
        finally:
            ground.close()
    said = agent.stderr()
    assert "numba compiles them" not in said and "not compiled ahead of time" not in said, said
    (start,) = log_events(tmp_path, 1, "start")
    assert start["kernels"] == "ahead"
