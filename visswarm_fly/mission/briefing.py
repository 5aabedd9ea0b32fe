"""What a mission will do, in words a pilot reads before a flight (`visswarm-fly check`).

Pure: a validated `Mission` in, a `Briefing` out (no I/O, no clock). It walks the steps in
order with what each agent will be when the step reaches it (in the air or on the ground,
swarming or holding, with a target, a direction or none) by the rules of the agents'
lifecycle (`decisions.lifecycle`), and warns of what is legal but probably not meant: a step
that reaches no one, a `release` of agents without a target, a target that agents will
refuse (below the ground, outside the geofence, the walls or the altitude band), a trigger
that cannot fire before `sim.duration`, a step after everyone has landed, and a run whose
cost grows with the square of the agents. With a `world`, what is in it, each class's
response, and its own warnings (`mission.briefing_world`). `sim` and `mission run` print the
same warnings.

The start rule: at mission time 0 (swarm on) an agent that no step has given a target has
none: it is a follower.
"""

from __future__ import annotations

from dataclasses import dataclass

from visswarm_fly.mission.briefing_world import world_lines, world_warnings
from visswarm_fly.mission.cost import quadratic_warning
from visswarm_fly.mission.physical import point_problem
from visswarm_fly.mission.schema import (
    After,
    At,
    BoxFence,
    LandAction,
    Mission,
    ReleaseAction,
    SpeedAction,
    Step,
    SwarmAction,
    TakeoffAction,
    TargetAction,
    Until,
)


@dataclass(frozen=True)
class Briefing:
    """The text of `check`: `lines` (what will happen) and `warnings` (one line each)."""

    lines: tuple[str, ...]
    warnings: tuple[str, ...]


@dataclass
class _Agent:
    """What one agent is when a step reaches it (the lifecycle's view, statically)."""

    airborne: bool = True
    swarming: bool = True
    goal: str = ""  # "" (a follower), "target", "here" or "direction"


def ids_text(ids: tuple[int, ...] | list[int], total: int) -> str:
    """`all N`, or the ids with runs folded (`1-4, 7`)."""
    ids = sorted(ids)
    if not ids:
        return "no one"
    if len(ids) == total and total > 1:
        return f"all {total}"
    runs: list[str] = []
    start = prev = ids[0]
    for i in [*ids[1:], None]:
        if i is not None and i == prev + 1:
            prev = i
            continue
        runs.append(str(start) if start == prev else f"{start}-{prev}")
        if i is not None:
            start = prev = i
    return ("agent " if len(ids) == 1 else "agents ") + ", ".join(runs)


def _point(p: tuple[float, ...]) -> str:
    return "[" + ", ".join(f"{c:g}" for c in p) + "]"


def _trigger_text(step: Step, first: bool) -> str:
    t = step.trigger
    if isinstance(t, At):
        return f"at {t.time:g} s"
    if isinstance(t, After):
        return f"{t.delay:g} s after {'the start' if first else 'the previous step'}"
    assert isinstance(t, Until)
    conditions = []
    if t.com_within is not None:
        conditions.append(f"the centre of mass is within {t.com_within:g} m of the last target")
    if t.speed_below is not None:
        conditions.append(f"the swarm is slower than {t.speed_below:g} m/s")
    text = "when " + " and ".join(conditions) if conditions else ""
    if t.timeout is not None:
        later = f"{t.timeout:g} s after {'the start' if first else 'the previous step'}"
        text = f"{text}, or at the latest {later}" if text else f"{later} (timeout)"
    return text


def _action_text(step: Step, total: int) -> str:
    a = step.action
    who = ids_text(a.agents, total)
    if isinstance(a, TargetAction):
        if a.here:
            return f"{who} hold where they are (target here)"
        if a.position is not None:
            return f"{who} get the target {_point(a.position)}: leaders"
        assert a.direction is not None
        return f"{who} get the direction {_point(tuple(round(c, 3) for c in a.direction))}"
    if isinstance(a, ReleaseAction):
        return f"{who} drop their target or direction: followers"
    if isinstance(a, SpeedAction):
        speed = f" at {a.target:g} m/s" if a.target is not None else ""
        return f"{who}: self-propulsion {'on' + speed if a.on else 'off'}"
    if isinstance(a, SwarmAction):
        return f"{who}: swarm {'on (followers until given a target)' if a.on else 'off (hold)'}"
    if isinstance(a, TakeoffAction):
        return f"{who} on the ground take off to {a.altitude:g} m"
    assert isinstance(a, LandAction)
    return f"{who} land"


class _Walk:
    """The steps in order, with each agent's state and the earliest time each can fire."""

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.total = mission.swarm.agents
        self.agents = {i: _Agent() for i in mission.agent_ids}
        self.warnings: list[str] = []
        self.earliest = 0.0  # s, the earliest mission time the previous step can fire
        self.has_reference = False  # a target position was set (for com_within)
        self.never = False  # a previous step can never fire
        self.all_landed_at: int | None = None

    def warn(self, step: Step, text: str) -> None:
        name = f" ({step.name})" if step.name else ""
        self.warnings.append(f"step {step.index}{name}: {text}")

    def timing(self, step: Step) -> str:
        """Advance the earliest firing time; '' or why the step cannot fire in time."""
        t, duration = step.trigger, self.mission.sim.duration
        if self.never:
            return ""
        if isinstance(t, At):
            self.earliest = max(self.earliest, t.time)
        elif isinstance(t, After):
            self.earliest += t.delay
        else:
            assert isinstance(t, Until)
            can_hold = t.com_within is None or self.has_reference
            if not can_hold and t.timeout is None:
                self.never = True
                return ("can never fire: com_within needs a target position from an earlier "
                        "step, and there is no timeout")
            if not can_hold:
                assert t.timeout is not None
                self.earliest += t.timeout
        if self.earliest > duration:
            self.never = True
            return (f"cannot fire before {self.earliest:g} s, after sim.duration "
                    f"({duration:g} s): the simulator ends first")
        return ""

    def apply(self, step: Step) -> None:
        """What the step does to each agent it names, with the warnings it earns."""
        a = step.action
        named = [self.agents[i] for i in a.agents]
        if self.all_landed_at is not None and not isinstance(a, TakeoffAction):
            self.warn(step, f"comes after every agent has landed (step {self.all_landed_at}): "
                      "it reaches no one")
            return
        if isinstance(a, TargetAction | ReleaseAction | SpeedAction):
            self._in_swarm(step, named)
        elif isinstance(a, SwarmAction):
            self._swarm(step, named, a.on)
        elif isinstance(a, TakeoffAction):
            grounded = [s for s in named if not s.airborne]
            if not grounded:
                self.warn(step, "takeoff reaches no one: every agent it names is in the air "
                          "(in flight the prelude takes off before mission time 0)")
            for s in grounded:
                s.airborne, s.swarming = True, False
        else:
            assert isinstance(a, LandAction)
            if not any(s.airborne for s in named):
                self.warn(step, "land reaches no one: every agent it names is on the ground")
            for s in named:
                s.airborne, s.swarming, s.goal = False, False, ""
            if not any(s.airborne for s in self.agents.values()):
                self.all_landed_at = step.index

    def _in_swarm(self, step: Step, named: list[_Agent]) -> None:
        a = step.action
        kind = {TargetAction: "target", ReleaseAction: "release", SpeedAction: "speed"}[type(a)]
        ids = a.agents
        refused = [i for i, s in zip(ids, named, strict=True) if not s.swarming]
        if refused:
            every = ids_text(refused, self.total)
            if len(refused) == len(ids):
                every = "every agent it names"
            why = "only with the swarm on (they hold or are on the ground)"
            self.warn(step, f"{kind} refused by {every}: {why}")
        reached = [(i, s) for i, s in zip(ids, named, strict=True) if s.swarming]
        if isinstance(a, ReleaseAction):
            idle = [i for i, s in reached if not s.goal]
            if idle:
                who = ids_text(idle, self.total)
                why = "a no-op (they are followers already)"
                self.warn(step, f"release of {who} without a target: {why}")
            for _, s in reached:
                s.goal = ""
        elif isinstance(a, TargetAction):
            if a.position is not None:
                self.has_reference = True
                problem = point_problem(self.mission, a.position, tuple(i for i, _ in reached))
                if problem:
                    self.warn(step, f"target {problem}: the agents refuse it")
            for _, s in reached:
                s.goal = "here" if a.here else "target" if a.position is not None else "direction"

    def _swarm(self, step: Step, named: list[_Agent], on: bool) -> None:
        ids = step.action.agents
        if on:
            grounded = [i for i, s in zip(ids, named, strict=True) if not s.airborne]
            if grounded:
                who = ids_text(grounded, self.total)
                self.warn(step, f"swarm on refused by {who}: on the ground")
            for s in named:
                if s.airborne and not s.swarming:
                    s.swarming, s.goal = True, ""  # the start rule: no target
        else:
            for s in named:
                s.swarming = False


def roles_text(agents: dict[int, _Agent], total: int) -> list[str]:
    """Leaders and followers of a moment, one line each."""
    groups: dict[str, list[int]] = {}
    for i, s in agents.items():
        role = {"": "followers (no target: held to the swarm by sight alone)",
                "target": "leaders (a target position)", "direction": "leaders (a direction)",
                "here": "holding their place (target here)"}[s.goal]
        if not s.airborne:
            role = "on the ground"
        elif not s.swarming:
            role = "holding (swarm off)"
        groups.setdefault(role, []).append(i)
    return [f"  {role}: {ids_text(ids, total)}" for role, ids in groups.items()]


def _limits(mission: Mission) -> list[str]:
    f, c, sim = mission.flight, mission.controller, mission.sim
    fence = f.geofence
    if fence is None:
        fence_text = "none (flight.geofence)"
    elif isinstance(fence, BoxFence):
        fence_text = f"box {_point(fence.min)}..{_point(fence.max)} m"
    else:
        fence_text = (f"cylinder about {_point(fence.center)}, radius {fence.radius:g} m, "
                      f"{fence.floor:g}..{fence.ceiling:g} m")
    band = c.altitude_band
    walls = c.walls
    observation = mission.observation
    distance = "unlimited" if observation.range is None else f"{observation.range:g} m"
    lines = [
        "limits:",
        f"  geofence: {fence_text}",
        f"  altitude band: {f'{band.min:g}..{band.max:g} m' if band else 'none'}",
        f"  walls: {f'{_point(walls.min)}..{_point(walls.max)} m' if walls else 'none'}",
        f"  flight: take-off {f.takeoff_altitude:g} m, speed <= {f.max_speed:g} m/s, "
        f"acceleration <= {f.max_accel:g} m/s^2",
        f"  simulator: {sim.duration:g} s, speed <= {sim.max_speed:g} m/s, "
        f"acceleration <= {sim.max_accel:g} m/s^2",
        f"  seeing: range {distance}, blind spots {observation.blind_spots}, "
        f"controller {c.response}",
    ]
    if mission.groups:
        lines.append(f"  {len(mission.groups)} agent group(s) with settings of their own")
    return lines


def mission_warnings(mission: Mission) -> tuple[str, ...]:
    """The warnings of `brief(mission)` alone (what `sim` and `mission run` print)."""
    return brief(mission).warnings


def brief(mission: Mission) -> Briefing:
    """What `mission` will do, and what in it is probably not meant."""
    total = mission.swarm.agents
    walk = _Walk(mission)
    lines = [
        f"mission {mission.name} ({mission.source}): {total} agent(s), ids 1-{total}, "
        f"radius {mission.swarm.radius:g} m",
        "before mission time 0 (flight): arm, take off to "
        f"{mission.flight.takeoff_altitude:g} m, fly to the start positions, hover; "
        "the simulator starts there",
        "mission time 0: swarm on for every agent; an agent that no step gives a target is a "
        "follower",
    ]
    steps: list[str] = []
    at_start: list[str] | None = None
    for step in mission.steps:
        problem = walk.timing(step)
        if problem:
            walk.warn(step, problem)
        t = step.trigger
        at_zero = (isinstance(t, At) and t.time == 0.0) or (
            isinstance(t, After) and t.delay == 0.0 and walk.earliest == 0.0
        )
        if at_start is None and (walk.never or not at_zero):
            at_start = roles_text(walk.agents, total)
        name = f" \"{step.name}\"" if step.name else ""
        steps.append(f"  {step.index}{name}: {_trigger_text(step, step.index == 0)}: "
                     f"{_action_text(step, total)}")
        walk.apply(step)
    lines.append("at mission time 0, after the steps that fire then:")
    lines.extend(at_start if at_start is not None else roles_text(walk.agents, total))
    lines.append("steps:" if steps else "steps: none")
    lines.extend(steps)
    lines.extend(_limits(mission))
    lines.extend(world_lines(mission))
    walk.warnings.extend(world_warnings(mission))
    if mission.faults:
        lines.append(f"faults (`visswarm-fly rehearse` injects them; sim and flight do not): "
                     f"{', '.join(mission.faults)}")
    cost = quadratic_warning(mission)
    if cost:
        walk.warnings.append(cost)
    return Briefing(tuple(lines), tuple(walk.warnings))


__all__ = ["Briefing", "brief", "ids_text", "mission_warnings"]
