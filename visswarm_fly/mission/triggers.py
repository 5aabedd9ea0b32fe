"""Mission step triggers: which steps fire now, and how (docs/simulator.md, "Mission steps").

Pure logic, no clock of its own: the caller (`mission.interpreter`, which the simulator
and the ground station run) feeds mission time, the swarm's centre of mass and its speed,
and gets back the steps that fire, in order. Several steps can fire at the same instant.

- `at: T` fires when mission time t >= T                                   (how "at")
- `after: D` fires D s after the previous step fired (mission start first) (how "after")
- `until: {com_within, speed_below, timeout}` fires when every condition given holds
  (how "condition"), or when `timeout` s have passed since the previous step (how
  "timeout"). `com_within` is the distance (m) from the centre of mass to the target
  position set last by a fired `target` step (it cannot hold before one fired);
  `speed_below` bounds the swarm speed |v_swarm| (m/s). Without a swarm (no agent drawn:
  in hold, goto, swarm or failsafe) no condition holds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from visswarm_fly.mission.schema import After, At, Step, TargetAction, Until


@dataclass(frozen=True)
class FiredStep:
    """A step that fired at mission time `time` (s); `how` is at/after/condition/timeout."""

    step: Step
    time: float
    how: str


class StepSequencer:
    """Walks a mission's steps in order; `due()` returns the ones that fire now."""

    def __init__(self, steps: Sequence[Step]) -> None:
        self.steps = tuple(steps)
        self.next_index = 0
        self.last_fired_at = 0.0
        self.last_target: npt.NDArray[np.float64] | None = None  # m, W: the last target position
        self.fired: list[FiredStep] = []

    @property
    def finished(self) -> bool:
        """Every step has fired."""
        return self.next_index >= len(self.steps)

    def _how(
        self,
        step: Step,
        t: float,
        com: npt.ArrayLike | None,
        swarm_speed: float | None,
    ) -> str | None:
        trigger = step.trigger
        # A tiny tolerance so that a time that is a whole number of control ticks fires on
        # that tick despite float rounding of k / control_hz.
        eps = 1e-9
        if isinstance(trigger, At):
            return "at" if t + eps >= trigger.time else None
        if isinstance(trigger, After):
            return "after" if t + eps >= self.last_fired_at + trigger.delay else None
        assert isinstance(trigger, Until)
        holds = com is not None and swarm_speed is not None
        if holds and trigger.com_within is not None:
            if self.last_target is None:
                holds = False
            else:
                distance = float(np.linalg.norm(np.asarray(com, dtype=float) - self.last_target))
                holds = distance <= trigger.com_within
        if holds and trigger.speed_below is not None:
            holds = swarm_speed is not None and swarm_speed < trigger.speed_below
        if holds and (trigger.com_within is not None or trigger.speed_below is not None):
            return "condition"
        if trigger.timeout is not None and t + eps >= self.last_fired_at + trigger.timeout:
            return "timeout"
        return None

    def due(
        self,
        t: float,
        com: npt.ArrayLike | None = None,
        swarm_speed: float | None = None,
    ) -> list[FiredStep]:
        """The steps that fire at mission time `t` (s), given the swarm's state (None: no swarm).

        A `target` step with a position that fires becomes the reference of later
        `com_within` conditions, also within the same call.
        """
        fired: list[FiredStep] = []
        while not self.finished:
            step = self.steps[self.next_index]
            how = self._how(step, t, com, swarm_speed)
            if how is None:
                break
            record = FiredStep(step=step, time=t, how=how)
            fired.append(record)
            self.fired.append(record)
            self.last_fired_at = t
            self.next_index += 1
            action = step.action
            if isinstance(action, TargetAction) and action.position is not None:
                self.last_target = np.asarray(action.position, dtype=float)
        return fired
