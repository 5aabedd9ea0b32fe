"""Configuration of the model: frozen dataclasses, defaults from spec/model.md section 6.

These are plain values; loading and validating them from a mission file is the job of
`visswarm_fly.mission.loader`. Units: metres, seconds, radians, m/s, m/s².
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Response = Literal["spherical", "planar"]
BlindSpots = Literal["none", "vertical", "uvdar"]


@dataclass(frozen=True)
class ObservationConfig:
    """How an agent sees: image size, range limit, blind spots, noise and heading rate."""

    resolution: tuple[int, int] = (181, 360)  # (h rows, w columns)
    radius: float = 0.5  # m, sphere radius drawn for every agent (mission swarm.radius)
    range: float | None = None  # m, centre distance; None = unlimited
    blind_spots: BlindSpots = "none"
    noise_std: float = 0.0  # m, per axis, Gaussian, drawn afresh each frame
    heading_rate: float = 0.0  # rad/s, counter-clockwise (ENU)


@dataclass(frozen=True)
class PIDGains:
    """A PID with output norm clipped to `max`, weighted by `strength` in a_aug."""

    kp: float
    ki: float
    kd: float
    max: float
    strength: float = 1.0


@dataclass(frozen=True)
class SpeedConfig:
    """Self-propulsion: a PID on |v| toward `target` (m/s), applied along v/|v|."""

    target: float = 2.0
    kp: float = 0.9
    ki: float = 0.1
    kd: float = 0.5
    max: float = 0.5
    strength: float = 1.0


@dataclass(frozen=True)
class AltitudeBandConfig:
    """A PID on the signed distance to [min, max] (0 inside), acting on z only."""

    min: float = 5.0
    max: float = 30.0
    kp: float = 0.7
    ki: float = 0.05
    kd: float = 1.3
    max_accel: float = 5.0  # the `max` key of the mission's altitude_band (output norm clip)
    strength: float = 1.0


@dataclass(frozen=True)
class WallsConfig:
    """An axis-aligned box whose faces push inward: 0 at `reach` from a face, `gain` at it."""

    min: tuple[float, float, float]
    max: tuple[float, float, float]
    reach: float = 15.0  # m
    gain: float = 3.0  # m/s² at the wall
    strength: float = 1.0


DEFAULT_TARGET_GAINS = PIDGains(kp=0.2, ki=0.0, kd=0.9, max=0.5)


@dataclass(frozen=True)
class ControllerConfig:
    """The augmented controller of spec section 4 (simulator defaults of section 6)."""

    response: Response = "spherical"
    s_rep: float = 80.0
    s_att: float = 2.7
    s_vis: float = 1.5
    drag: float = 0.05  # D, 1/s
    turning: float | None = None  # limiter K in [0, 1], None = off
    target: PIDGains = DEFAULT_TARGET_GAINS
    speed: SpeedConfig | None = None
    altitude_band: AltitudeBandConfig | None = None
    walls: WallsConfig | None = None
