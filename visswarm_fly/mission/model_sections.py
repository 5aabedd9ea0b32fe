"""Reading the model's sections of a mission: `observation` (and its `fadar`) and
`controller` (its target PID, speed, altitude band and walls), each over a base it inherits
from (the swarm's, for an agent group). Units as in docs/model.md: m, s, rad, Hz.
"""

from __future__ import annotations

from visswarm_fly.core.params import (
    BLIND_SPOTS,
    RESPONSES,
    AltitudeBandConfig,
    ControllerConfig,
    ObservationConfig,
    PIDGains,
    SpeedConfig,
    WallsConfig,
)
from visswarm_fly.mission.fields import Section, kind, optional_section, read, whole_numbers
from visswarm_fly.mission.schema import FadarConfig
from visswarm_fly.mission.world import read_classes

MAX_PIXELS = 10_000_000  # observation.resolution h·w (the default is 181·360 = 65 160)
FADAR_RATES = (1.0, 30.0)  # Hz, observation.fadar.rate: the thesis's 10 Hz up to the loop's 30
MAX_DELAY = 10.0  # s, observation.fadar.delay/jitter/horizon


def read_observation(s: Section, base: ObservationConfig) -> ObservationConfig:
    resolution = s.raw("resolution", None)
    if resolution is None:
        res = base.resolution
    else:
        pixels = whole_numbers(resolution, 2)
        if pixels is None:
            problem = f"must be [h, w], two whole numbers, got {kind(resolution)}"
            raise s.error(problem, "resolution")
        h, w = pixels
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
        blind_spots=s.choice("blind_spots", base.blind_spots, BLIND_SPOTS),
        noise_std=s.number("noise_std", base.noise_std, minimum=0.0),
        heading_rate=s.number("heading_rate", base.heading_rate),
        obstacle=classes.get("obstacle", base.obstacle),
        outsider=classes.get("outsider", base.outsider),
    )


def read_fadar(s: Section) -> FadarConfig:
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
    lo = s.vector("min", 3, base.min) if base else s.vector("min", 3)
    hi = s.vector("max", 3, base.max) if base else s.vector("max", 3)
    if any(a >= b for a, b in zip(lo, hi, strict=True)):
        raise s.error(f"every component of min {list(lo)} must be below max {list(hi)}", "min")
    return WallsConfig(
        min=lo,
        max=hi,
        reach=s.number("reach", base.reach if base else 15.0, positive=True),
        gain=s.number("gain", base.gain if base else 3.0, minimum=0.0),
        strength=s.number("strength", base.strength if base else 1.0, minimum=0.0),
    )


def read_controller(s: Section, base: ControllerConfig) -> ControllerConfig:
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
        response=s.choice("response", base.response, RESPONSES),
        s_rep=s.number("s_rep", base.s_rep, minimum=0.0),
        s_att=s.number("s_att", base.s_att, minimum=0.0),
        s_vis=s.number("s_vis", base.s_vis, minimum=0.0),
        drag=s.number("drag", base.drag, minimum=0.0),
        turning=s.number("turning", base.turning, minimum=0.0, maximum=1.0),
        target=target,
        speed=optional_section(s, "speed", base.speed, _speed, SpeedConfig()),
        altitude_band=optional_section(
            s, "altitude_band", base.altitude_band, _altitude_band, AltitudeBandConfig()
        ),
        walls=walls,
    )


__all__ = ["FADAR_RATES", "MAX_DELAY", "MAX_PIXELS", "read_controller", "read_fadar",
           "read_observation"]
