"""The one loader of mission files: YAML -> validated, frozen `Mission`.

A bad file fails with one line, `FILE: FIELD: PROBLEM`, as a `MissionError`. Every default
is the documented one (docs/simulator.md); unknown keys and duplicate keys are errors.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from visswarm_fly.core.params import (
    DEFAULT_TARGET_GAINS,
    AltitudeBandConfig,
    ControllerConfig,
    ObservationConfig,
    PIDGains,
    SpeedConfig,
    WallsConfig,
)
from visswarm_fly.dynamics import WindConfig
from visswarm_fly.errors import InputError, quoted
from visswarm_fly.mission.faults import parse_fault
from visswarm_fly.mission.fields import (
    MAX_AGENTS,
    MISSING,
    MissionError,
    Section,
    T,
    kind,
    read,
)
from visswarm_fly.mission.physical import check_start
from visswarm_fly.mission.schema import (
    Action,
    After,
    AgentGroup,
    At,
    BoxFence,
    CylinderFence,
    FadarConfig,
    FlightConfig,
    LandAction,
    Mission,
    Origin,
    ReleaseAction,
    SimConfig,
    SpeedAction,
    Step,
    SwarmAction,
    SwarmConfig,
    TakeoffAction,
    TargetAction,
    Trigger,
    Until,
    Vec3,
    grid_positions,
)
from visswarm_fly.mission.world import check_starts, read_classes, read_world, world_observation
from visswarm_fly.yaml_file import parse_yaml, read_text

MAX_PHYSICS_HZ = 10_000  # sim.physics_hz and sim.control_hz, Hz
MAX_NAME = 200  # characters of `name` (run directories take the first 64, made safe)
MAX_PIXELS = 10_000_000  # observation.resolution h·w (the default is 181·360 = 65 160)
FADAR_RATES = (1.0, 30.0)  # Hz, observation.fadar.rate: the thesis's 10 Hz up to the loop's 30
MAX_DELAY = 10.0  # s, observation.fadar.delay/jitter/horizon
# m, swarm.start.jitter: an offset per axis around each start; the jittered starts are
# checked again where the simulator draws them (`physical.check_start`)
MAX_JITTER = 100.0

# --------------------------------------------------------------------------- sections


def _observation(s: Section, base: ObservationConfig) -> ObservationConfig:
    resolution = s.raw("resolution", None)
    if resolution is None:
        res = base.resolution
    else:
        if (
            not isinstance(resolution, list | tuple)
            or len(resolution) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in resolution)
        ):
            problem = f"must be [h, w], two whole numbers, got {kind(resolution)}"
            raise s.error(problem, "resolution")
        h, w = int(resolution[0]), int(resolution[1])
        if h < 3 or w < 4:
            raise s.error(f"must be at least [3, 4], got [{h}, {w}]", "resolution")
        if h * w > MAX_PIXELS:
            raise s.error(
                f"must have at most {MAX_PIXELS:g} pixels (h·w), got [{h}, {w}]", "resolution"
            )
        res = (h, w)
    classes = read(s.section("classes"), lambda c: read_classes(c, base)) or {}
    return ObservationConfig(
        resolution=res,
        radius=base.radius,
        range=s.number("range", base.range, positive=True),
        blind_spots=s.choice("blind_spots", base.blind_spots, ("none", "vertical", "uvdar")),  # type: ignore[arg-type]
        noise_std=s.number("noise_std", base.noise_std, minimum=0.0),
        heading_rate=s.number("heading_rate", base.heading_rate),
        obstacle=classes.get("obstacle", base.obstacle),
        outsider=classes.get("outsider", base.outsider),
    )


def _fadar(s: Section) -> FadarConfig:
    """`observation.fadar`: the shared positions' rate, the simulator's network model and
    the latency compensation (schema.FadarConfig)."""
    d = FadarConfig()
    lo, hi = FADAR_RATES
    return FadarConfig(
        rate=s.number("rate", d.rate, minimum=lo, maximum=hi),
        delay=s.number("delay", d.delay, minimum=0.0, maximum=MAX_DELAY),
        jitter=s.number("jitter", d.jitter, minimum=0.0, maximum=MAX_DELAY),
        loss=s.number("loss", d.loss, minimum=0.0, maximum=0.99),
        compensate=s.boolean("compensate", d.compensate),
        horizon=s.number("horizon", d.horizon, positive=True, maximum=MAX_DELAY),
        extrapolate=s.choice("extrapolate", d.extrapolate, ("velocity", "acceleration")),
    )


def _pid(s: Section, base: PIDGains) -> PIDGains:
    return PIDGains(
        kp=s.number("kp", base.kp, minimum=0.0),
        ki=s.number("ki", base.ki, minimum=0.0),
        kd=s.number("kd", base.kd, minimum=0.0),
        max=s.number("max", base.max, positive=True),
        strength=s.number("strength", base.strength, minimum=0.0),
    )


def _speed(s: Section, base: SpeedConfig) -> SpeedConfig:
    return SpeedConfig(
        target=s.number("target", base.target, minimum=0.0),
        kp=s.number("kp", base.kp, minimum=0.0),
        ki=s.number("ki", base.ki, minimum=0.0),
        kd=s.number("kd", base.kd, minimum=0.0),
        max=s.number("max", base.max, positive=True),
        strength=s.number("strength", base.strength, minimum=0.0),
    )


def _altitude_band(s: Section, base: AltitudeBandConfig) -> AltitudeBandConfig:
    band = AltitudeBandConfig(
        min=s.number("min", base.min),
        max=s.number("max", base.max),
        kp=s.number("kp", base.kp, minimum=0.0),
        ki=s.number("ki", base.ki, minimum=0.0),
        kd=s.number("kd", base.kd, minimum=0.0),
        max_accel=s.number("max_accel", base.max_accel, positive=True),
        strength=s.number("strength", base.strength, minimum=0.0),
    )
    if band.min > band.max:
        raise s.error(f"min ({band.min:g}) is above max ({band.max:g})", "min")
    return band


def _walls(s: Section, base: WallsConfig | None) -> WallsConfig:
    lo = s.vector("min", 3, base.min if base else MISSING)
    hi = s.vector("max", 3, base.max if base else MISSING)
    if any(a >= b for a, b in zip(lo, hi, strict=True)):
        raise s.error(f"every component of min {list(lo)} must be below max {list(hi)}", "min")
    return WallsConfig(
        min=lo,
        max=hi,
        reach=s.number("reach", base.reach if base else 15.0, positive=True),
        gain=s.number("gain", base.gain if base else 3.0, minimum=0.0),
        strength=s.number("strength", base.strength if base else 1.0, minimum=0.0),
    )


def _optional(
    s: Section, key: str, base: T | None, reader: Callable[[Section, T], T], default: T
) -> T | None:
    """A sub-section that is `null` (off), absent (inherit `base`) or a mapping (on)."""
    if not s.has(key):
        return base
    sub = s.section(key)
    if sub is None:
        return None
    result = reader(sub, base if base is not None else default)
    sub.done()
    return result


def _controller(s: Section, base: ControllerConfig) -> ControllerConfig:
    target = base.target
    if s.has("target"):
        sub = s.section("target", required=True)
        assert sub is not None
        target = _pid(sub, base.target)
        sub.done()
    walls: WallsConfig | None = base.walls
    if s.has("walls"):
        sub = s.section("walls")
        walls = None
        if sub is not None:
            walls = _walls(sub, base.walls)
            sub.done()
    return ControllerConfig(
        response=s.choice("response", base.response, ("spherical", "planar")),  # type: ignore[arg-type]
        s_rep=s.number("s_rep", base.s_rep, minimum=0.0),
        s_att=s.number("s_att", base.s_att, minimum=0.0),
        s_vis=s.number("s_vis", base.s_vis, minimum=0.0),
        drag=s.number("drag", base.drag, minimum=0.0),
        turning=s.number("turning", base.turning, minimum=0.0, maximum=1.0),
        target=target,
        speed=_optional(s, "speed", base.speed, _speed, SpeedConfig()),
        altitude_band=_optional(
            s, "altitude_band", base.altitude_band, _altitude_band, AltitudeBandConfig()
        ),
        walls=walls,
    )


def _wind(s: Section, base: WindConfig) -> WindConfig:
    """`sim.wind`: steady [east, north, up] m/s², gust_std m/s², gust_tau s, seed."""
    return WindConfig(
        steady=s.vector("steady", 3, base.steady),
        gust_std=s.number("gust_std", base.gust_std, minimum=0.0),
        gust_tau=s.number("gust_tau", base.gust_tau, positive=True),
        seed=s.integer("seed", base.seed, minimum=0),
    )


def _sim(s: Section, base: SimConfig) -> SimConfig:
    sim = SimConfig(
        duration=s.number("duration", base.duration, positive=True),
        physics_hz=s.integer("physics_hz", base.physics_hz, minimum=1, maximum=MAX_PHYSICS_HZ),
        control_hz=s.integer("control_hz", base.control_hz, minimum=1, maximum=MAX_PHYSICS_HZ),
        max_speed=s.number("max_speed", base.max_speed, positive=True),
        max_accel=s.number("max_accel", base.max_accel, positive=True),
        seed=s.integer("seed", base.seed, minimum=0, maximum=2**32 - 1),
        lag=s.number("lag", base.lag, minimum=0.0),
        wind=_optional(s, "wind", base.wind, _wind, WindConfig()),
        ground_friction=s.boolean("ground_friction", base.ground_friction),
    )
    if sim.physics_hz % sim.control_hz:
        raise s.error(
            f"must divide physics_hz ({sim.physics_hz}), got {sim.control_hz}", "control_hz"
        )
    return sim


def _geofence(s: Section) -> BoxFence | CylinderFence:
    if s.has("radius") and (s.has("min") or s.has("max")):
        raise s.error("give either radius (a cylinder) or min/max (a box), not both", "radius")
    if s.has("radius"):
        center = s.vector("center", 2, (0.0, 0.0))
        ceiling = s.number("ceiling")
        floor = s.number("floor", -1.0)
        if floor >= ceiling:
            raise s.error(f"must be above floor ({floor:g}), got {ceiling:g}", "ceiling")
        return CylinderFence(
            center=center, radius=s.number("radius", positive=True), ceiling=ceiling, floor=floor
        )
    lo, hi = s.vector("min", 3), s.vector("max", 3)
    if any(a >= b for a, b in zip(lo, hi, strict=True)):
        raise s.error(f"every component of min {list(lo)} must be below max {list(hi)}", "min")
    return BoxFence(min=lo, max=hi)


def _flight(s: Section) -> FlightConfig:
    d = FlightConfig()
    flight = FlightConfig(
        takeoff_altitude=s.number("takeoff_altitude", d.takeoff_altitude, positive=True),
        max_speed=s.number("max_speed", d.max_speed, positive=True),
        max_accel=s.number("max_accel", d.max_accel, positive=True),
        peer_timeout=s.number("peer_timeout", d.peer_timeout, positive=True),
        silent_peer_hold=s.number("silent_peer_hold", d.silent_peer_hold, minimum=0.0),
        pose_timeout=s.number("pose_timeout", d.pose_timeout, positive=True),
        ground_hold_after=s.number("ground_hold_after", d.ground_hold_after, positive=True),
        ground_land_after=s.number("ground_land_after", d.ground_land_after, positive=True),
        stall_timeout=s.number("stall_timeout", d.stall_timeout, positive=True),
        brake_time=s.number("brake_time", d.brake_time, positive=True),
        max_clock_offset=s.number("max_clock_offset", d.max_clock_offset, positive=True),
        geofence=read(s.section("geofence"), _geofence),
    )
    if flight.ground_land_after < flight.ground_hold_after:
        raise s.error(
            f"must be >= ground_hold_after ({flight.ground_hold_after:g})", "ground_land_after"
        )
    return flight


def _start(s: Section, agents: int) -> tuple[tuple[Vec3, ...], float]:
    jitter = s.number("jitter", 0.0, minimum=0.0, maximum=MAX_JITTER)
    grid = s.section("grid")
    if grid is not None:
        if s.has("positions"):
            raise s.error("give either grid or positions, not both", "positions")
        shape = grid.raw("shape")
        if (
            not isinstance(shape, list | tuple)
            or len(shape) != 3
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in shape)
        ):
            problem = f"must be [nx, ny, nz], whole numbers >= 1, got {kind(shape)}"
            raise grid.error(problem, "shape")
        spacing = grid.number("spacing", positive=True)
        center = grid.vector("center", 3, (0.0, 0.0, 10.0))
        grid.done()
        nx, ny, nz = (int(v) for v in shape)
        if nx * ny * nz != agents:
            raise grid.error(
                f"{nx}x{ny}x{nz} = {nx * ny * nz} places for {agents} agents (swarm.agents)",
                "shape",
            )
        return grid_positions((nx, ny, nz), spacing, center), jitter
    rows = s.raw("positions")
    if not isinstance(rows, list) or len(rows) != agents:
        raise s.error(f"must be a list of {agents} [x, y, z] rows, got {kind(rows)}", "positions")
    rows_read: tuple[Vec3, ...] = tuple(
        cast(Vec3, s.check_vector(row, f"positions[{i}]", 3)) for i, row in enumerate(rows)
    )
    return rows_read, jitter


def _agents(s: Section, key: str, count: int) -> tuple[int, ...]:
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


def _step(s: Section, index: int, count: int) -> Step:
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
    agents = _agents(a, "agents", count)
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
            direction = tuple(c / norm for c in direction)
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


def _group(
    s: Section,
    count: int,
    controller: ControllerConfig,
    observation: ObservationConfig,
    sim: SimConfig,
) -> AgentGroup:
    agents = _agents(s, "agents", count)
    c, o, m = s.section("controller"), s.section("observation"), s.section("sim")
    if o is not None and o.has("fadar"):
        raise o.error("is set for the whole swarm only (top-level observation.fadar)", "fadar")
    group = AgentGroup(
        agents=agents,
        controller=read(c, lambda x: _controller(x, controller)) or controller,
        observation=read(o, lambda x: _observation(x, observation)) or observation,
        sim=read(m, lambda x: _sim(x, sim)) or sim,
    )
    return group


# --------------------------------------------------------------------------- entry points


def parse_mission(data: Any, source: str = "<mission>") -> Mission:
    """Validate already-parsed YAML data (a mapping) into a `Mission`."""
    top = Section(source, "", data)
    name = top.string("name", Path(source).stem if source != "<mission>" else "mission")
    if any(ord(c) < 32 or ord(c) == 127 for c in name) or len(name) > MAX_NAME:
        raise top.error(
            f"must be at most {MAX_NAME} characters, no control characters, got {quoted(name)}",
            "name",
        )

    swarm_section = top.section("swarm", required=True)
    assert swarm_section is not None
    agents = swarm_section.integer("agents", minimum=1, maximum=MAX_AGENTS)
    radius = swarm_section.number("radius", 0.5, positive=True)
    start_section = swarm_section.section("start", required=True)
    assert start_section is not None
    positions, jitter = _start(start_section, agents)
    start_section.done()
    swarm_section.done()
    swarm = SwarmConfig(agents=agents, radius=radius, start_positions=positions, jitter=jitter)

    origin = read(
        top.section("origin"),
        lambda s: Origin(
            lat=s.number("lat", Origin.lat, minimum=-90.0, maximum=90.0),
            lon=s.number("lon", Origin.lon, minimum=-180.0, maximum=180.0),
            alt=s.number("alt", Origin.alt),
        ),
    ) or Origin()

    world_section = top.section("world")
    world = read(world_section, lambda s: read_world(s, agents))
    if world_section is not None and world is not None:
        check_starts(world_section, world, positions, radius)
    base_observation = world_observation(ObservationConfig(radius=radius), world)
    observation_section = top.section("observation")
    fadar = FadarConfig()
    if observation_section is not None:
        fadar = read(observation_section.section("fadar"), _fadar) or fadar
    observation = read(observation_section, lambda s: _observation(s, base_observation)) or (
        base_observation
    )
    controller = (
        read(top.section("controller"), lambda s: _controller(s, ControllerConfig()))
        or ControllerConfig()
    )
    sim = read(top.section("sim"), lambda s: _sim(s, SimConfig())) or SimConfig()
    flight = read(top.section("flight"), _flight) or FlightConfig()

    raw_steps = top.raw("steps", None) or []
    if not isinstance(raw_steps, list):
        raise top.error(f"must be a list of steps, got {kind(raw_steps)}", "steps")
    steps = tuple(
        read(Section(source, f"steps[{i}]", raw), lambda s, i=i: _step(s, i, agents))  # type: ignore[misc]
        for i, raw in enumerate(raw_steps)
    )

    raw_faults = top.raw("faults", None) or []
    if not isinstance(raw_faults, list):
        raise top.error(f"must be a list of fault specs, got {kind(raw_faults)}", "faults")
    for i, spec in enumerate(raw_faults):
        if not isinstance(spec, str):
            raise top.error(f"must be a fault spec string, got {kind(spec)}", f"faults[{i}]")
        try:
            parse_fault(spec, tuple(range(1, agents + 1)))
        except ValueError as error:
            raise top.error(str(error), f"faults[{i}]") from None

    raw_groups = top.raw("groups", None) or []
    if not isinstance(raw_groups, list):
        raise top.error(f"must be a list of agent groups, got {kind(raw_groups)}", "groups")
    groups = tuple(
        read(
            Section(source, f"groups[{i}]", raw),
            lambda s: _group(s, agents, controller, observation, sim),
        )
        for i, raw in enumerate(raw_groups)
    )
    seen: set[int] = set()
    for i, group in enumerate(groups):
        assert group is not None
        twice = seen.intersection(group.agents)
        if twice:
            raise MissionError(f"{source}: groups[{i}].agents: id {min(twice)} is in two groups")
        seen.update(group.agents)
    top.done()
    mission = Mission(
        name=name,
        source=source,
        swarm=swarm,
        origin=origin,
        observation=observation,
        controller=controller,
        sim=sim,
        flight=flight,
        steps=steps,  # type: ignore[arg-type]
        groups=groups,  # type: ignore[arg-type]
        fadar=fadar,
        faults=tuple(str(s).strip() for s in raw_faults),
        world=world,
    )
    check_start(mission)
    return mission


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file; raise `MissionError` (one line) when it is bad."""
    source = str(path)
    try:
        data = parse_yaml(read_text(path), source)
    except MissionError:
        raise
    except InputError as error:  # the file's size, encoding or YAML
        raise MissionError(str(error)) from None
    return parse_mission(data, source)


def replace_sim(mission: Mission, **changes: Any) -> Mission:
    """The same mission with some `sim` values changed (command-line overrides)."""
    sim = dataclasses.replace(mission.sim, **changes)
    groups = tuple(
        dataclasses.replace(g, sim=dataclasses.replace(g.sim, **changes)) for g in mission.groups
    )
    return dataclasses.replace(mission, sim=sim, groups=groups)


__all__ = ["DEFAULT_TARGET_GAINS", "MissionError", "load_mission", "parse_mission", "replace_sim"]
