"""The one loader of mission files: YAML -> validated, frozen `Mission`.

A bad file fails with one line, `FILE: FIELD: PROBLEM`, as a `MissionError`. Every default
is the documented one (docs/simulator.md); unknown keys and duplicate keys are errors.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TypedDict, Unpack

from visswarm_fly.core.params import (
    DEFAULT_TARGET_GAINS,
    ControllerConfig,
    ObservationConfig,
)
from visswarm_fly.dynamics import WindConfig
from visswarm_fly.errors import InputError, quoted
from visswarm_fly.mission.faults import parse_fault
from visswarm_fly.mission.fields import (
    MAX_AGENTS,
    MissionError,
    Section,
    kind,
    optional_section,
    read,
    whole_numbers,
)
from visswarm_fly.mission.model_sections import read_controller, read_fadar, read_observation
from visswarm_fly.mission.physical import check_start
from visswarm_fly.mission.schema import (
    AgentGroup,
    BoxFence,
    CylinderFence,
    FadarConfig,
    FlightConfig,
    Mission,
    Origin,
    SimConfig,
    SwarmConfig,
    Vec3,
    grid_positions,
)
from visswarm_fly.mission.step_sections import read_agents, read_step
from visswarm_fly.mission.world import check_starts, read_world, world_observation
from visswarm_fly.yaml_file import parse_yaml, read_text

MAX_PHYSICS_HZ = 10_000  # sim.physics_hz and sim.control_hz, Hz
MAX_NAME = 200  # characters of `name` (run directories take the first 64, made safe)
# m, swarm.start.jitter: an offset per axis around each start; the jittered starts are
# checked again where the simulator draws them (`physical.check_start`)
MAX_JITTER = 100.0

# --------------------------------------------------------------------------- sections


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
        wind=optional_section(s, "wind", base.wind, _wind, WindConfig()),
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
        counts = whole_numbers(shape, 3, minimum=1)
        if counts is None:
            problem = f"must be [nx, ny, nz], whole numbers >= 1, got {kind(shape)}"
            raise grid.error(problem, "shape")
        spacing = grid.number("spacing", positive=True)
        center = grid.vector("center", 3, (0.0, 0.0, 10.0))
        grid.done()
        nx, ny, nz = counts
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
        s.check_vector(row, f"positions[{i}]", 3) for i, row in enumerate(rows)
    )
    return rows_read, jitter


def _group(
    s: Section,
    count: int,
    controller: ControllerConfig,
    observation: ObservationConfig,
    sim: SimConfig,
) -> AgentGroup:
    agents = read_agents(s, "agents", count)
    c, o, m = s.section("controller"), s.section("observation"), s.section("sim")
    if o is not None and o.has("fadar"):
        raise o.error("is set for the whole swarm only (top-level observation.fadar)", "fadar")
    group = AgentGroup(
        agents=agents,
        controller=read(c, lambda x: read_controller(x, controller)) or controller,
        observation=read(o, lambda x: read_observation(x, observation)) or observation,
        sim=read(m, lambda x: _sim(x, sim)) or sim,
    )
    return group


# --------------------------------------------------------------------------- entry points


def parse_mission(data: object, source: str = "<mission>") -> Mission:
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
        fadar = read(observation_section.section("fadar"), read_fadar) or fadar
    observation = read(observation_section, lambda s: read_observation(s, base_observation)) or (
        base_observation
    )
    controller = (
        read(top.section("controller"), lambda s: read_controller(s, ControllerConfig()))
        or ControllerConfig()
    )
    sim = read(top.section("sim"), lambda s: _sim(s, SimConfig())) or SimConfig()
    flight = read(top.section("flight"), _flight) or FlightConfig()

    raw_steps = top.raw("steps", None) or []
    if not isinstance(raw_steps, list):
        raise top.error(f"must be a list of steps, got {kind(raw_steps)}", "steps")
    steps = tuple(
        read(Section(source, f"steps[{i}]", raw), lambda s, i=i: read_step(s, i, agents))  # type: ignore[misc]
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


class SimChanges(TypedDict, total=False):
    """Values of `SimConfig` fields to change (their units there), each optional."""

    duration: float
    physics_hz: int
    control_hz: int
    max_speed: float
    max_accel: float
    seed: int
    lag: float
    wind: WindConfig | None
    ground_friction: bool


def replace_sim(mission: Mission, **changes: Unpack[SimChanges]) -> Mission:
    """The same mission with some `sim` values changed (command-line overrides)."""
    sim = dataclasses.replace(mission.sim, **changes)
    groups = tuple(
        dataclasses.replace(g, sim=dataclasses.replace(g.sim, **changes)) for g in mission.groups
    )
    return dataclasses.replace(mission, sim=sim, groups=groups)


__all__ = ["DEFAULT_TARGET_GAINS", "MissionError", "SimChanges", "load_mission", "parse_mission",
           "replace_sim"]
