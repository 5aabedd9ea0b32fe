"""The flying agent's tasks and what ends them.

Four tasks do the work: the control loop (`control`, at the agent's control rate), the
pose publisher (`pose`), the status publisher (`status`, at the agent's status rate) and
the effects (`effects`). Two end the run: a stop signal (`stop`), and another process
with our id or our own key revoked (`duplicate`: left, exit 2, only once idle and
disarmed). A task that crashes is logged (`crash`) and started again while the vehicle is
armed or in the air; once the agent may exit, the crash ends the run (exit 1).
"""

from __future__ import annotations

import asyncio
import sys
from collections.abc import Callable, Coroutine

from visswarm_fly.agent.control_loop import ControlLoop
from visswarm_fly.agent.run_log import RunLog


class TaskSupervisor:
    """The tasks of `control` until `stop` is set or `exit_code` is decided (rates in Hz).

    `exit_code` after `run()`: None when a stop signal ended it, 2 after a duplicate-id or
    revoked-key exit, 1 when a crash ended it (`run()` raises the task's error)."""

    def __init__(self, control: ControlLoop, stop: asyncio.Event, log: RunLog,
                 control_hz: float, status_hz: float) -> None:
        self.control = control
        self.stop = stop
        self.log = log
        self.control_hz = control_hz
        self.status_hz = status_hz
        self.exit_code: int | None = None

    async def run(self) -> None:
        """Run the agent's tasks until a stop signal or a duplicate-id exit. A task that
        crashes is logged and started again while the vehicle is armed or in the air."""
        control = self.control
        factories: dict[str, Callable[[], Coroutine[object, object, None]]] = {
            "control": lambda: control.run(1.0 / self.control_hz),
            "pose": lambda: control.publish_poses(),
            "status": lambda: control.publish_status(1.0 / self.status_hz),
            "effects": lambda: control.run_effects(),
            "stop": lambda: self._wait_stop(),
            "duplicate": lambda: self._watch_duplicate(),
        }
        tasks = {name: asyncio.create_task(make(), name=name) for name, make in factories.items()}
        try:
            while True:
                done, _ = await asyncio.wait(tasks.values(), return_when=asyncio.FIRST_COMPLETED)
                ended = {task.get_name() for task in done}
                if ended & {"stop", "duplicate"}:
                    if "duplicate" in ended and not self.stop.is_set():
                        self.exit_code = 2
                    return
                for task in done:
                    error = task.exception()
                    name = task.get_name()
                    self.log.event("crash", task=name, error=repr(error))
                    if control.life.may_exit(control.vehicle.snapshot().armed):
                        self.exit_code = 1
                        raise error or RuntimeError(f"task {name} ended")
                    tasks[name] = asyncio.create_task(factories[name](), name=name)
        finally:
            for task in tasks.values():
                task.cancel()
            await asyncio.gather(*tasks.values(), return_exceptions=True)

    async def _wait_stop(self) -> None:
        await self.stop.wait()

    async def _watch_duplicate(self) -> None:
        """Another process puts poses with our id (the control loop holds, or keeps
        landing), or our own key was revoked (it lands): the agent reports and leaves
        (exit 2) only once idle and disarmed."""
        while True:
            await asyncio.sleep(0.2)
            life = self.control.life
            why, flag = (life.duplicate, "--id") if life.duplicate else (life.revoked, "--keys")
            if why and life.may_exit(self.control.vehicle.snapshot().armed):
                self.log.event("refused", reason=why)
                print(f"visswarm-fly agent: {flag}: {why}", file=sys.stderr)
                return


__all__ = ["TaskSupervisor"]
