"""Who led and what state each agent was in, over a run's time, from its summary.json.

Pure: a summary dict in, typed events out (no files, no clocks).

- Role (leader = has a target, follower = has none): every agent starts a follower; a fired
  step's `target` makes its agents leaders from the step's time, a `release` followers.
  That is what the simulator and the ground station record (`steps_fired`); a run
  directory holds no other role information.
- State: `swarm` from the start. A fired `land` step, and in a flight record (`commands`)
  a `land` or `abort` the agent did not refuse, make it `landing`; a `hold` makes it
  `hold`; the agent's own `failsafe` entry `failsafe`; an accepted `resume` `swarm` again.
"""

from __future__ import annotations

from dataclasses import dataclass

from visswarm_fly.json_value import JsonObject
from visswarm_fly.rundir.fired_steps import fired_steps, step_time

ROLES = ("follower", "leader")
STATES = ("swarm", "hold", "landing", "failsafe")

_COMMAND_STATES = {"land": "landing", "abort": "landing", "hold": "hold", "failsafe": "failsafe",
                   "resume": "swarm"}


@dataclass(frozen=True)
class Change:
    """From time `t` (s, mission time) agent `agent` has `value` (a role or a state)."""

    t: float
    agent: int
    value: str


@dataclass(frozen=True)
class StepMark:
    """A fired mission step, for the timeline: when, which, its label."""

    t: float
    index: int
    label: str


def _agents(value: object, ids: tuple[int, ...]) -> list[int]:
    if value == "all":
        return list(ids)
    if isinstance(value, list):
        return [a for a in value if isinstance(a, int) and not isinstance(a, bool) and a in ids]
    if isinstance(value, int) and not isinstance(value, bool) and value in ids:
        return [value]
    return []


def _steps(summary: JsonObject) -> list[JsonObject]:
    good = [s for s in fired_steps(summary) if isinstance(s.get("time"), int | float)]
    return sorted(good, key=step_time)


def role_changes(summary: JsonObject, ids: tuple[int, ...]) -> list[Change]:
    """The role changes of the fired steps, in time order (everyone starts a follower)."""
    changes: list[Change] = []
    for step in _steps(summary):
        for key, role in (("target", "leader"), ("release", "follower")):
            action = step.get(key)
            if isinstance(action, dict):
                for agent in _agents(action.get("agents"), ids):
                    changes.append(Change(step_time(step), agent, role))
    return changes


def state_changes(summary: JsonObject, ids: tuple[int, ...]) -> list[Change]:
    """The state changes of the fired steps and the flight record, in time order."""
    changes: list[Change] = []
    for step in _steps(summary):
        land = step.get("land")
        if isinstance(land, dict):
            for agent in _agents(land.get("agents"), ids):
                changes.append(Change(step_time(step), agent, "landing"))
    commands = summary.get("commands", [])
    for entry in commands if isinstance(commands, list) else []:
        if not isinstance(entry, dict):
            continue
        state = _COMMAND_STATES.get(str(entry.get("kind")))
        t = entry.get("t")
        if state is None or not isinstance(t, int | float) or isinstance(t, bool):
            continue
        acks = entry.get("acks")
        acks = acks if isinstance(acks, dict) else {}
        for agent in _agents(entry.get("target"), ids):
            answer = acks.get(str(agent))
            if isinstance(answer, dict) and answer.get("accepted") is False:
                continue  # refused: the agent stayed as it was
            if state == "swarm" and not isinstance(answer, dict):
                continue  # a resume counts only where the agent accepted it
            changes.append(Change(float(t), agent, state))
    return sorted(changes, key=lambda c: c.t)


def step_marks(summary: JsonObject) -> list[StepMark]:
    """Every fired step with its label ("index: name"), in time order."""
    marks: list[StepMark] = []
    for step in _steps(summary):
        index = step.get("index")
        index = index if isinstance(index, int) and not isinstance(index, bool) else -1
        name = str(step.get("name") or step.get("how") or "")
        label = f"{index}: {name}" if name else str(index)
        marks.append(StepMark(step_time(step), index, label))
    return marks


__all__ = ["ROLES", "STATES", "Change", "StepMark", "role_changes", "state_changes", "step_marks"]
