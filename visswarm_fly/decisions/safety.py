"""The agent's safety decisions: pure functions of the facts, with every timestamp passed in.

Nothing here reads a clock or touches the vehicle: the control loop gathers the facts
(times in seconds on one monotonic clock, positions in local ENU about the mission origin,
m), asks these functions, and carries out what they say. That keeps every reaction
unit-testable with exact times.

Reactions (docs/agent.md lists them with their timeouts):

- ground station silent > `flight.ground_hold_after`: hold; > `flight.ground_land_after`: land
- own position invalid (no fix, non-finite) or older than `flight.pose_timeout`: hold
- outside `flight.geofence` (box, or cylinder with floor and ceiling): hold and report
- beyond the agent's own hard limits (`physical.HardLimits`: `--max-radius` horizontally
  from the mission origin, `--max-altitude` above it), whatever the mission's geofence:
  hold and report. The fence flown is so never wider than the mission's, and never
  wider than the agent's own; a mission without a geofence still has the hard one.
- `resume` (back into the swarm from failsafe/hold) only when `resume_blocker` finds nothing
- `takeoff` only when `takeoff_blocker` finds no airborne peer within `TAKEOFF_CLEARANCE`
  (horizontally) of the spot: the climb is straight up, and climbing peers are not drawn;
  and when `takeoff_limit_blocker` finds its top within the hard limits
- every acceleration command is clamped to `flight.max_accel` (norm) and stops pushing
  along the velocity once the speed reaches `flight.max_speed`; every velocity command is
  clamped to `flight.max_speed` (norm); a non-finite command becomes zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.mission.physical import DEFAULT_LIMITS, HardLimits
from visswarm_fly.mission.schema import BoxFence, CylinderFence, FlightConfig

FloatArray = NDArray[np.float64]


class Reaction(StrEnum):
    """What a safety check asks for, in rising severity."""

    OK = "ok"
    HOLD = "hold"
    LAND = "land"


_SEVERITY = {Reaction.OK: 0, Reaction.HOLD: 1, Reaction.LAND: 2}


@dataclass(frozen=True)
class Verdict:
    """One check's reaction and, unless OK, why (goes into status `last_error`)."""

    reaction: Reaction
    reason: str = ""


OK = Verdict(Reaction.OK)


def worst(*verdicts: Verdict) -> Verdict:
    """The most severe of several verdicts (the first of equals), OK if none."""
    result = OK
    for verdict in verdicts:
        if _SEVERITY[verdict.reaction] > _SEVERITY[result.reaction]:
            result = verdict
    return result


def ground_link_verdict(now: float, last_heard: float, flight: FlightConfig) -> Verdict:
    """Ground station silence: hold after `ground_hold_after` s, land after `ground_land_after` s.

    `last_heard` is when the last valid command or heartbeat arrived (or when the agent
    started, if nothing ever did). Only meaningful in the air; the caller skips it on the ground.
    """
    silent = now - last_heard
    if silent > flight.ground_land_after:
        return Verdict(Reaction.LAND, f"ground station silent for {silent:.1f} s")
    if silent > flight.ground_hold_after:
        return Verdict(Reaction.HOLD, f"ground station silent for {silent:.1f} s")
    return OK


def own_position_verdict(
    now: float, stamp: float | None, position: ArrayLike | None, flight: FlightConfig
) -> Verdict:
    """Own position missing, non-finite, or older than `pose_timeout` s: hold."""
    if stamp is None or position is None:
        return Verdict(Reaction.HOLD, "own position invalid: no position")
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not _finite(p):
        return Verdict(Reaction.HOLD, "own position invalid: not finite")
    age = now - stamp
    if age > flight.pose_timeout:
        return Verdict(Reaction.HOLD, f"own position stale: {age:.2f} s old")
    return OK


def geofence_verdict(position: ArrayLike, fence: BoxFence | CylinderFence | None) -> Verdict:
    """Outside the mission geofence (local ENU, m): hold and report. No fence: OK."""
    if fence is None:
        return OK
    point = _point(position)
    if fence.contains(point):
        return OK
    return Verdict(
        Reaction.HOLD,
        f"outside geofence at ({point[0]:.1f}, {point[1]:.1f}, {point[2]:.1f})",
    )


def hard_limit_verdict(position: ArrayLike, limits: HardLimits) -> Verdict:
    """Beyond the agent's own hard limits (local ENU about the mission origin, m): hold
    and report why, whatever the mission's geofence says."""
    point = _point(position)
    problem = limits.point_problem(point)
    if not problem:
        return OK
    return Verdict(Reaction.HOLD, f"beyond this agent's hard limits: {problem}")


def _point(position: ArrayLike) -> tuple[float, float, float]:
    """The first three values of `position` as floats (a vector (3,): without indexing)."""
    p = np.asarray(position, dtype=float)
    if p.shape == (3,):
        x, y, z = p.tolist()
        return x, y, z
    return float(p[0]), float(p[1]), float(p[2])


def airborne_verdict(
    now: float,
    commanding: bool,
    ground_last_heard: float,
    position_stamp: float | None,
    position: ArrayLike | None,
    flight: FlightConfig,
    limits: HardLimits = DEFAULT_LIMITS,
) -> Verdict:
    """The safety reaction for an agent in the air, at `now` (s, monotonic).

    Ground station silent long: LAND (from any airborne state). While `commanding`
    (goto/swarm) only: ground station silent, own position invalid or stale, outside
    the geofence, or beyond the agent's own hard `limits`: HOLD, the first of these
    found. Otherwise OK.
    """
    ground = ground_link_verdict(now, ground_last_heard, flight)
    if ground.reaction is Reaction.LAND or not commanding:
        return ground if ground.reaction is Reaction.LAND else OK
    checks = [ground, own_position_verdict(now, position_stamp, position, flight)]
    if position is not None:
        checks.append(geofence_verdict(position, flight.geofence))
        checks.append(hard_limit_verdict(position, limits))
    for verdict in checks:
        if verdict.reaction is not Reaction.OK:
            return verdict
    return OK


RESUME_LINK_DOWN = "autopilot link down"
RESUME_ON_GROUND = "on the ground"


def resume_blocker(
    now: float,
    link_up: bool,
    in_air: bool,
    position_stamp: float | None,
    position: ArrayLike | None,
    ground_last_heard: float,
    flight: FlightConfig,
    limits: HardLimits = DEFAULT_LIMITS,
) -> str:
    """Why re-entering the swarm is unsafe now ("" when it is safe), the first reason found:
    autopilot link down, on the ground, own position invalid or stale, outside the
    geofence or beyond the agent's own hard `limits`, ground station silent. Times s on
    one monotonic clock; position ENU m."""
    if not link_up:
        return RESUME_LINK_DOWN
    if not in_air:
        return RESUME_ON_GROUND
    own = own_position_verdict(now, position_stamp, position, flight)
    if own.reaction is not Reaction.OK:
        return own.reason
    assert position is not None
    for fence in (geofence_verdict(position, flight.geofence),
                  hard_limit_verdict(position, limits)):
        if fence.reaction is not Reaction.OK:
            return fence.reason
    ground = ground_link_verdict(now, ground_last_heard, flight)
    if ground.reaction is not Reaction.OK:
        return ground.reason
    return ""


TAKEOFF_CLEARANCE = 3.0  # m, horizontal: the safety distance (`core.metrics.SAFETY_DISTANCE`)


def takeoff_blocker(
    position: ArrayLike | None,
    airborne: Sequence[tuple[int, ArrayLike]],
    clearance: float = TAKEOFF_CLEARANCE,
) -> str:
    """Why climbing straight up from `position` is unsafe now ("" when it is not): the
    nearest of the `airborne` peers (id, position) closer than `clearance` horizontally,
    at any height. Positions ENU m. A take-off climbs straight up and a climbing vehicle is
    not drawn by its peers, so nobody else keeps clear of it: a vehicle hovering over the
    spot would be hit from below. An unknown own
    position blocks nothing here (the autopilot refuses to arm without a fix)."""
    if position is None:
        return ""
    here = np.asarray(position, dtype=float).reshape(3)
    nearest: tuple[float, int] | None = None
    for peer_id, there in airborne:
        aside = float(np.hypot(*(np.asarray(there, dtype=float).reshape(3)[:2] - here[:2])))
        if aside < clearance and (nearest is None or aside < nearest[0]):
            nearest = (aside, peer_id)
    if nearest is None:
        return ""
    return (f"takeoff refused: agent {nearest[1]} is in the air {nearest[0]:.1f} m from this "
            f"spot (clearance {clearance:g} m)")


def takeoff_limit_blocker(
    position: ArrayLike | None, altitude: float, limits: HardLimits
) -> str:
    """Why a take-off climbing `altitude` m straight up from `position` (ENU m; None:
    unknown, taken as the origin's ground) would end beyond the agent's own hard
    `limits` ("" when it would not)."""
    here = (0.0, 0.0, 0.0)
    if position is not None:
        p = np.asarray(position, dtype=float).reshape(3)
        here = (float(p[0]), float(p[1]), float(p[2]))
    top = (here[0], here[1], here[2] + altitude)
    problem = limits.point_problem(top)
    return f"takeoff refused: climbing to {problem}" if problem else ""


def clamp_norm(vector: ArrayLike, limit: float) -> FloatArray:
    """`vector` (3,) scaled down to norm `limit` if longer; a non-finite vector becomes zero."""
    v: FloatArray = np.asarray(vector, dtype=np.float64).reshape(3)
    if not _finite(v):
        return np.zeros(3)
    norm = _norm(v)
    if norm > limit > 0.0:
        scaled: FloatArray = v * (limit / norm)
        return scaled
    if limit <= 0.0:
        return np.zeros(3)
    return v.copy()


def clamp_acceleration(
    acceleration: ArrayLike, velocity: ArrayLike, max_accel: float, max_speed: float
) -> FloatArray:
    """An acceleration command (m/s², any frame) safe to send.

    Clamped to norm `max_accel`; when the speed |velocity| (same frame, m/s) is at or
    above `max_speed`, the part of the command that would speed the vehicle up further
    (the positive component along the velocity) is removed, so the swarm never
    accelerates past the limit but can always brake and turn.
    """
    a = clamp_norm(acceleration, max_accel)
    v = np.asarray(velocity, dtype=float).reshape(3)
    if not _finite(v):
        return a
    speed = _norm(v)
    if speed >= max_speed and speed > 0.0:
        unit = v / speed
        along = float(a @ unit)
        if along > 0.0:
            a = a - along * unit
    return a


def _finite(v: FloatArray) -> bool:
    """Whether each component of `v` (3,) is finite (`np.isfinite`'s test, without arrays)."""
    x, y, z = v.tolist()
    return math.isfinite(x) and math.isfinite(y) and math.isfinite(z)


def _norm(v: FloatArray) -> float:
    """|v| of a vector (3,) as `np.linalg.norm` computes it: the square root of v · v."""
    flat = v.ravel(order="K")
    return math.sqrt(flat.dot(flat))


def clamp_velocity(velocity: ArrayLike, max_speed: float) -> FloatArray:
    """A velocity command (m/s) clamped to norm `max_speed`; non-finite becomes zero."""
    return clamp_norm(velocity, max_speed)


def clamp_yaw_rate(rate: float, limit: float) -> float:
    """A yaw-rate command (rad/s) within ±`limit`; non-finite becomes zero."""
    if not math.isfinite(rate):
        return 0.0
    rate = rate if rate < limit else limit  # max(-limit, min(limit, rate)) at every tick
    return rate if rate > -limit else -limit
