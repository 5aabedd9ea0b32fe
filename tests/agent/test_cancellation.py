"""The agent's tasks end when they are cancelled, whatever else happens in that instant.

At shutdown `_run_tasks` cancels every task and waits for them. Python 3.11's
`asyncio.wait_for` loses a cancellation that arrives in the loop iteration in which the
future it waits on is done: it returns that future's result instead of raising. The pose
loop waited for each fresh fix that way, so a fix arriving with the shutdown's cancel let
the loop run on and the agent never stopped (a fault flight's agent SIGKILLed 8 s after
its SIGTERM, on the ground and disarmed; seen in CI and in two loaded runs). The package
uses `asyncio.timeout` instead, which keeps the cancellation.
"""

from __future__ import annotations

import asyncio
import re
from collections.abc import Callable
from pathlib import Path

import visswarm_fly
from visswarm_fly.agent.publishing import PosePublisher
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.rehearsal.virtual_loop import World


class _Telemetry:
    """What the pose loop reads of a vehicle: the fresh-fix callback and the snapshot (no
    position: nothing is published, the loop only waits for fixes)."""

    def __init__(self) -> None:
        self.on_position: Callable[[], None] | None = None

    def snapshot(self) -> VehicleSnapshot:
        return VehicleSnapshot()


def test_the_pose_loop_ends_when_cancelled_in_the_instant_a_fix_arrives() -> None:
    async def scenario() -> bool:
        vehicle = _Telemetry()
        poses = PosePublisher(1, vehicle, None, lambda: "idle", lambda: 0.5,  # type: ignore[arg-type]
                              lambda error: None)
        task = asyncio.create_task(poses.run(lambda: 0.1))
        loop = asyncio.get_running_loop()
        for _ in range(100):  # until the loop waits for a fix (its callback is in place)
            await asyncio.sleep(0.01)
            if vehicle.on_position is not None:
                break
        await asyncio.sleep(0.01)  # inside the 50 ms wait for the fix
        assert vehicle.on_position is not None
        # MAVSDK's thread reports a fix (the event is set on the loop's next iteration)
        # and the shutdown cancels the task in that same iteration, after it.
        vehicle.on_position()
        loop.call_soon(task.cancel)
        done, _ = await asyncio.wait({task}, timeout=5.0)
        if not done:  # the cancellation was lost: the loop runs on
            task.cancel()
            await asyncio.wait({task}, timeout=5.0)
        return task in done and task.cancelled()

    world = World()  # virtual time: "inside the 50 ms wait" holds whatever the machine does
    try:
        cancelled = world.run_until_complete(world.node("agent"), scenario())
    finally:
        world.close()
    assert cancelled, "the pose loop went on after its cancellation"


def test_the_package_never_uses_asyncio_wait_for() -> None:
    """Each of its uses could lose a shutdown's cancellation on Python 3.11 (above)."""
    package = Path(visswarm_fly.__file__).parent
    pattern = re.compile(r"asyncio\.wait_for\(|from asyncio import .*\bwait_for\b")
    found = [f"{path.relative_to(package.parent)}:{n}"
             for path in sorted(package.rglob("*.py"))
             for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
             if pattern.search(line)]
    assert found == []
