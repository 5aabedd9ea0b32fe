"""Configuration of the model: frozen dataclasses, defaults from docs/model.md section 6.

These are plain values; loading and validating them from a mission file is the job of
`visswarm_fly.mission.loader`. Units: metres, seconds, radians, m/s, m/s².
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

Response = Literal["spherical", "planar"]
BlindSpots = Literal["none", "vertical", "uvdar"]
RESPONSES: tuple[Response, ...] = ("spherical", "planar")
BLIND_SPOTS: tuple[BlindSpots, ...] = ("none", "vertical", "uvdar")
ClassLaw = Literal["area", "width", "near"]


@dataclass(frozen=True)
class ClassResponse:
    """How an agent draws and answers one class of the semantic image (obstacles, outsiders).

    `range` (m): outsiders by centre distance, obstacles by hit distance along each pixel's
    ray; None = unlimited. `law` "area": the peers' law (s_rep on the area, s_att on the
    edges, the controller's response set); "width": per image row within `band` (rad) of the
    horizon, each run of lit columns of angular width w (rad) pushes s_rep·w^exponent m/s²
    horizontally away from its centre azimuth, averaged over the band's rows (s_att unused);
    "near" (obstacles only): per image row within `band` of the horizon, each obstacle pixel
    of hit distance t (m) pushes s_rep·dφ·max(1/t - 1/range, 0)^exponent m/s² horizontally
    away from its azimuth (dφ = 2π/w rad; t >= 0.1 m), averaged over the band's rows, t first
    shortened by `lookahead` (s) times the observer's speed toward that pixel (if closing).
    `blind_spots` and `noise_std` (m, per axis) filter outsiders like peers (unused for
    obstacles, which are static geometry). The defaults of each class are
    `DEFAULT_CLASS_RESPONSES[name]`; a key left out keeps the class's default.
    """

    s_rep: float = 20.0
    s_att: float = 0.0
    range: float | None = None
    law: ClassLaw = "area"
    exponent: float = 3.0
    band: float = math.radians(10.0)
    blind_spots: BlindSpots = "none"
    noise_std: float = 0.0
    lookahead: float = 1.0  # s (near law: a pixel closed on at u m/s counts lookahead·u nearer)


# Obstacle default (docs/model.md, "Obstacles and outsiders"): the near law; at rest a 0.3 m
# pole pushes ~2.4 m/s² at 2 m and ~0.001 at 10 m, a wall of any width ~0.5 at 5 m.
OBSTACLE_RESPONSE = ClassResponse(s_rep=100.0, s_att=0.0, range=30.0, law="near")
OUTSIDER_RESPONSE = ClassResponse(s_rep=20.0, s_att=0.0, range=60.0, law="area")
DEFAULT_CLASS_RESPONSES: Mapping[str, ClassResponse] = MappingProxyType(
    {"obstacle": OBSTACLE_RESPONSE, "outsider": OUTSIDER_RESPONSE}
)


@dataclass(frozen=True)
class ObservationConfig:
    """How an agent sees: image size, range limit, blind spots, noise and heading rate."""

    resolution: tuple[int, int] = (181, 360)  # (h rows, w columns)
    radius: float = 0.5  # m, sphere radius drawn for every agent (mission swarm.radius)
    range: float | None = None  # m, centre distance; None = unlimited
    blind_spots: BlindSpots = "none"
    noise_std: float = 0.0  # m, per axis, Gaussian, drawn afresh each frame
    heading_rate: float = 0.0  # rad/s, counter-clockwise (ENU)
    # The world's classes (core/semantic.py); None = that class is not drawn (no world).
    obstacle: ClassResponse | None = None
    outsider: ClassResponse | None = None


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
    """The augmented controller of docs/model.md section 4 (simulator defaults of section 6)."""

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
