"""Reading a mission's `steps:` (each one trigger and one action) and the agent lists they
and `groups:` name. Times in s from mission time 0 (swarm on), positions ENU m.
"""

from __future__ import annotations

import math

from visswarm_fly.errors import quoted
from visswarm_fly.mission.fields import Section, kind
from visswarm_fly.mission.schema import (
    Action,
    After,
    At,
    LandAction,
    ReleaseAction,
    SpeedAction,
    Step,
    SwarmAction,
    TakeoffAction,
    TargetAction,
    Trigger,
    Until,
)


def read_agents(s: Section, key: str, count: int) -> tuple[int, ...]:
    value = s.raw(key)
    if value == "all":
        return tuple(range(1, count + 1))
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list) or not value:
        raise s.error(f"must be 'all' or a list of ids, got {kind(value)}", key)
    ids: list[int] = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= count:
            raise s.error(f"ids run from 1 to {count} (swarm.agents), got {quoted(v)}", key)
        if v in ids:
            raise s.error(f"id {v} is listed twice", key)
        ids.append(v)
    return tuple(ids)


_TRIGGERS = ("at", "after", "until")
HERE = "here"  # `target: {position: here}`: hold where the step finds each agent
_ACTIONS = ("target", "release", "speed", "swarm", "takeoff", "land")


def read_step(s: Section, index: int, count: int) -> Step:
    triggers = [k for k in _TRIGGERS if s.has(k)]
    if len(triggers) != 1:
        raise s.error(f"needs exactly one trigger of {', '.join(_TRIGGERS)}", None)
    trigger: Trigger
    if triggers[0] == "at":
        trigger = At(time=s.number("at", minimum=0.0))
    elif triggers[0] == "after":
        trigger = After(delay=s.number("after", minimum=0.0))
    else:
        u = s.section("until", required=True)
        assert u is not None
        trigger = Until(
            com_within=u.number("com_within", None, positive=True),
            speed_below=u.number("speed_below", None, positive=True),
            timeout=u.number("timeout", None, positive=True),
        )
        u.done()
        if trigger == Until():
            raise u.error("needs at least one of com_within, speed_below, timeout", None)
    actions = [k for k in _ACTIONS if s.has(k)]
    if len(actions) != 1:
        raise s.error(f"needs exactly one action of {', '.join(_ACTIONS)}", None)
    name = s.string("name", "")
    a = s.section(actions[0], required=True)
    assert a is not None
    action: Action
    agents = read_agents(a, "agents", count)
    if actions[0] == "target":
        written = a.data.get("position")
        here = written == HERE
        if isinstance(written, str) and not here:
            raise a.error(f"must be [x, y, z] or {HERE!r}, got {quoted(written)}", "position")
        if here:
            a.raw("position")
        position = None if here else a.vector("position", 3, None)
        direction = a.vector("direction", 3, None)
        if (position is None and not here) == (direction is None):
            problem = "give exactly one of position or direction (position may be 'here')"
            raise a.error(problem, None)
        if direction is not None:
            norm = math.hypot(*direction)  # no overflow for large components
            if norm < 1e-9:
                raise a.error("must not be the zero vector", "direction")
            direction = (direction[0] / norm, direction[1] / norm, direction[2] / norm)
        action = TargetAction(agents=agents, position=position, direction=direction, here=here)
    elif actions[0] == "release":
        action = ReleaseAction(agents=agents)
    elif actions[0] == "speed":
        action = SpeedAction(
            agents=agents,
            on=a.boolean("state"),
            target=a.number("target", None, minimum=0.0),
        )
    elif actions[0] == "swarm":
        action = SwarmAction(agents=agents, on=a.boolean("state"))
    elif actions[0] == "takeoff":
        action = TakeoffAction(agents=agents, altitude=a.number("altitude", positive=True))
    else:
        action = LandAction(agents=agents)
    a.done()
    return Step(index=index, trigger=trigger, action=action, name=name)


__all__ = ["HERE", "read_agents", "read_step"]
