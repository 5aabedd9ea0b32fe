"""The watchdog of a rehearsed agent: `agent.watchdog.Watchdog`'s checks and reaction, run
as a task on the agent's own node loop instead of a thread.

A real agent's watchdog thread outlives a stalled event loop; in a rehearsal an agent's
node runs or does not run as a whole (a frozen node stops its watchdog too, as SIGSTOP
stops every thread), so the watchdog looks at the same times at the same rate
(`Watchdog.check`), brakes at 20 Hz for `brake_time` and then holds, as the thread does.
"""

from __future__ import annotations

import asyncio

from visswarm_fly.agent.watchdog import BRAKE_RESEND_PERIOD, Watchdog


class LoopWatchdog(Watchdog):
    """A `Watchdog` whose looking runs on the event loop (see the module docstring)."""

    _task: asyncio.Task[None] | None = None

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._watch(), name="watchdog")

    def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()

    async def _watch(self) -> None:
        while True:
            await asyncio.sleep(self._poll_period())
            stalled_for = self.check()
            if stalled_for is None:
                continue
            self.trips += 1
            self.last_stall = stalled_for
            end = self._clock() + self.brake_time
            while self._clock() < end:
                self._call(self._brake)
                await asyncio.sleep(BRAKE_RESEND_PERIOD)
            self._tripped(stalled_for)
