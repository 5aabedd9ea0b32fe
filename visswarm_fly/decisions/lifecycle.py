"""The agent's lifecycle: a pure state machine from commands and vehicle events to effects.

No I/O and no clocks: the agent feeds it ground-station commands (`request`) and facts about
the vehicle (`on_*` events); it answers with a `Decision` (accepted or refused with a
reason, and the effects to carry out, in order). The agent carries the effects out on the
vehicle and the swarm controller, and acknowledges the command in `status/<id>`.

    idle --takeoff--> taking_off --(airborne)--> hold --goto--> goto --swarm on--> swarm
    swarm: target / direction / release / speed on|off; swarm off -> hold
    any airborne state --land--> landing --(landed)--> idle
    any airborne state --hold--> hold;  abort = hold, then land
    safety (ground silent, stale position, geofence) -> hold (or land) with a reason
    offboard lost / link lost / watchdog -> failsafe: the agent stops commanding and the
    autopilot's own failsafe acts; only a command (hold, land, goto, swarm on, resume)
    leaves it.
    resume: failsafe or hold (airborne) -> swarm, keeping the agent's target, direction or
    follower role; refused with the reason the agent's facts give when unsafe.
    autopilot link lost -> failsafe (landing stays landing); every command is refused
    until it is back; back -> hold if airborne (landing: land again), idle if on the ground.
    another process flies with our id -> hold (landing stays landing); nothing that starts
    flying is accepted any more; the agent leaves only once idle and disarmed.
    started with the vehicle already in the air (a restarted agent) -> failsafe: the
    autopilot holds it until a command takes it back.
    our own key revoked (the ground station's revocation list names us: the others drop
    our poses, we are invisible to them) -> land; nothing that starts flying is accepted
    any more; the agent leaves only once idle and disarmed.

Swarm on starts the swarm controller with no target (the start rule): the agent is a
follower until a command gives it a target, a direction, or `target here` (hold its place).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from visswarm_fly import orders
from visswarm_fly.decisions.effects import (
    Effect,
    Goto,
    Hold,
    Land,
    Release,
    SetDirection,
    SetSpeed,
    SetTarget,
    StopCommanding,
    SwarmOff,
    SwarmOn,
    Takeoff,
    TargetHere,
    Vec3,
    coordinates,
)


class State(StrEnum):
    IDLE = "idle"  # on the ground (landed, disarmed or about to arm)
    TAKING_OFF = "taking_off"
    HOLD = "hold"  # airborne, the autopilot holds position
    GOTO = "goto"  # airborne, flying to / holding a position setpoint
    SWARM = "swarm"  # airborne, the swarm controller commands accelerations
    LANDING = "landing"
    FAILSAFE = "failsafe"  # we stopped commanding; the autopilot's failsafe acts


AIRBORNE = frozenset({State.TAKING_OFF, State.HOLD, State.GOTO, State.SWARM, State.FAILSAFE})


@dataclass(frozen=True)
class Decision:
    accepted: bool
    reason: str = ""
    effects: tuple[Effect, ...] = field(default=())


def _refuse(reason: str) -> Decision:
    return Decision(False, reason)


def _accept(*effects: Effect, reason: str = "") -> Decision:
    return Decision(True, reason, effects)


@dataclass(frozen=True)
class Request:
    """A ground-station order, as the lifecycle decides on it: the `order` itself and
    `unsafe`, why the agent's facts make it unsafe now ("" = safe): resume, swarm on and
    takeoff from `safety.resume_blocker`, `clock.clock_blocker` and
    `safety.takeoff_blocker`; target and goto: why the point is no place to fly
    (`physical.point_refusal`)."""

    order: orders.Order
    unsafe: str = ""

    @property
    def kind(self) -> orders.CommandKind:
        """The order's kind (`orders.CommandKind`)."""
        return self.order.kind


# Commands handled outside the state machine (they never change the state).
PASSIVE_KINDS = frozenset({"heartbeat", "mission"})
# Commands that start or continue flying under the agent (refused under a duplicate id).
FLYING_KINDS = frozenset({"takeoff", "goto", "swarm", "resume"})
# Commands for the swarm controller (refused unless the swarm is on).
SWARM_KINDS = frozenset({"target", "direction", "release", "speed"})

# Reasons the lifecycle reports (status `reason`), for the ground station and the tests.
LINK_LOST = "autopilot link lost"
LINK_BACK_AIRBORNE = "autopilot link back: airborne, holding"
LINK_BACK_LANDING = "autopilot link back: landing"
LINK_BACK_GROUND = "autopilot link back: on the ground"
STARTED_AIRBORNE = "agent started with its vehicle in the air: the autopilot holds it"


class Lifecycle:
    """One class: its commands and events act on one state; the machine reads best whole.

    The state and the rules. `state` is read by status; change it only through methods."""

    def __init__(self, state: State = State.IDLE) -> None:
        self.state = state
        self.speed_on = False
        self.has_target = False
        self.last_reason = ""
        self.link_up = True  # the autopilot link (False between link lost and link back)
        self.duplicate = ""  # why our id is not ours alone ("" = it is)
        self.revoked = ""  # why our key is no longer trusted ("" = it is)

    @property
    def airborne(self) -> bool:
        return self.state in AIRBORNE

    @property
    def swarm_on(self) -> bool:
        return self.state is State.SWARM

    # ---- ground-station commands ----

    def request(self, req: Request) -> Decision:
        """Decide on one command; on acceptance the state changes at once."""
        if req.kind not in PASSIVE_KINDS and not self.link_up:
            return _refuse(f"{LINK_LOST}: {req.kind} refused until it is back")
        if req.kind in FLYING_KINDS and (self.duplicate or self.revoked):
            return _refuse(f"{self.duplicate or self.revoked}: {req.kind} refused")
        if req.kind in SWARM_KINDS and self.state is not State.SWARM:
            return _refuse(f"{req.kind} only with the swarm on, state is {self.state}")
        before = self.state
        decision = self._decide(req.order, req.unsafe)
        if decision.accepted and self.state is not before:
            self.last_reason = ""  # a command put the agent where it is
        return decision

    def _decide(self, order: orders.Order, unsafe: str) -> Decision:
        """The handler of `order`'s kind (`unsafe`: `Request.unsafe`)."""
        match order:
            case orders.Heartbeat():
                return _accept()
            case orders.MissionHandOut():
                return self._cmd_mission()
            case orders.Takeoff():
                return self._cmd_takeoff(order, unsafe)
            case orders.Hold():
                return self._cmd_hold()
            case orders.Land():
                return self._cmd_land()
            case orders.Abort():
                return self._cmd_abort()
            case orders.Goto():
                return self._cmd_goto(order, unsafe)
            case orders.Swarm():
                return self._cmd_swarm(order, unsafe)
            case orders.Resume():
                return self._cmd_resume(unsafe)
            case orders.Target():
                return self._cmd_target(order, unsafe)
            case orders.Direction():
                self.has_target = True
                return _accept(SetDirection(coordinates(order.direction)))
            case orders.Release():
                self.has_target = False
                return _accept(Release())
            case orders.Speed():
                self.speed_on = order.on
                return _accept(SetSpeed(order.on, order.speed))

    @property
    def reason(self) -> str:
        """Why the agent is in its state when an event (not a command) put it there."""
        return self.last_reason

    def _cmd_mission(self) -> Decision:
        if self.state is not State.IDLE:
            return _refuse(f"mission settings change only on the ground, state is {self.state}")
        return _accept()

    def _cmd_takeoff(self, order: orders.Takeoff, unsafe: str) -> Decision:
        """Climb to `order.altitude` (m above home), from idle and when safe."""
        if not order.altitude > 0.0:
            return _refuse("takeoff needs a positive altitude")
        if self.state is not State.IDLE:
            return _refuse(f"takeoff only from idle, state is {self.state}")
        if unsafe:
            return _refuse(unsafe)
        self.state = State.TAKING_OFF
        return _accept(Takeoff(order.altitude))

    def _cmd_hold(self) -> Decision:
        if not self.airborne:
            return _refuse(f"hold only in the air, state is {self.state}")
        self.state = State.HOLD
        return _accept(Hold())

    def _cmd_land(self) -> Decision:
        if self.state is State.LANDING:
            return _accept(reason="already landing")
        if not self.airborne:
            return _refuse(f"land only in the air, state is {self.state}")
        self.state = State.LANDING
        return _accept(Land())

    def _cmd_abort(self) -> Decision:
        if self.state is State.LANDING:
            return _accept(reason="already landing")
        if not self.airborne:
            return _refuse(f"abort only in the air, state is {self.state}")
        self.state = State.LANDING
        return _accept(Hold(), Land())

    def _cmd_goto(self, order: orders.Goto, unsafe: str) -> Decision:
        """Fly to `order.position` (m, local ENU), from hold, goto or failsafe, when safe."""
        if self.state not in (State.HOLD, State.GOTO, State.FAILSAFE):
            return _refuse(f"goto only from hold, goto or failsafe, state is {self.state}")
        if unsafe:
            return _refuse(unsafe)
        self.state = State.GOTO
        return _accept(Goto(coordinates(order.position)))

    def _cmd_swarm(self, order: orders.Swarm, unsafe: str) -> Decision:
        if order.on:
            if self.state is State.SWARM:
                return _accept(reason="swarm already on")
            if self.state not in (State.HOLD, State.GOTO, State.FAILSAFE):
                return _refuse(f"swarm on only from hold, goto or failsafe, state is {self.state}")
            if unsafe:
                return _refuse(unsafe)
            self.state = State.SWARM
            self.has_target = False
            self.speed_on = False
            return _accept(SwarmOn())
        if self.state is not State.SWARM:
            return _accept(reason="swarm already off")
        self.state = State.HOLD
        return _accept(SwarmOff(), Hold())

    def _cmd_resume(self, unsafe: str) -> Decision:
        if self.state not in (State.FAILSAFE, State.HOLD):
            return _refuse(f"resume only from failsafe or hold, state is {self.state}")
        if unsafe:
            return _refuse(unsafe)
        self.state = State.SWARM
        return _accept(SwarmOn(resume=True))

    def _cmd_target(self, order: orders.Target, unsafe: str) -> Decision:
        """The swarm's target `order.position` (m, local ENU), or where the agent is."""
        if unsafe:
            return _refuse(unsafe)
        self.has_target = True
        if order.position is None:
            return _accept(TargetHere())
        return _accept(SetTarget(coordinates(order.position)))

    # ---- vehicle and safety events ----

    def on_airborne(self) -> Decision:
        """Take-off finished (the vehicle reached its take-off altitude)."""
        if self.state is not State.TAKING_OFF:
            return _refuse(f"not taking off, state is {self.state}")
        self.state = State.HOLD
        return _accept()

    def on_takeoff_failed(self, reason: str) -> Decision:
        """Arming or take-off was refused: back on the ground, with the reason."""
        if self.state is not State.TAKING_OFF:
            return _refuse(f"not taking off, state is {self.state}")
        self.state = State.IDLE
        self.last_reason = reason
        return _accept(reason=reason)

    def on_landed(self) -> Decision:
        """The vehicle is on the ground (landed, or disarmed)."""
        if self.state in (State.IDLE, State.TAKING_OFF):
            return _refuse(f"landed event ignored in {self.state}")
        self.state = State.IDLE
        self.has_target = False
        self.speed_on = False
        return _accept()

    def on_safety_hold(self, reason: str) -> Decision:
        """A safety check asks for hold (stale position, geofence, ground station silent)."""
        if self.state not in (State.GOTO, State.SWARM):
            return _refuse(f"already not commanding in {self.state}")
        self.state = State.HOLD
        self.last_reason = reason
        return _accept(Hold(), reason=reason)

    def on_safety_land(self, reason: str) -> Decision:
        """A safety check asks for landing (ground station silent for long)."""
        if not self.airborne:
            return _refuse(f"not airborne in {self.state}")
        self.state = State.LANDING
        self.last_reason = reason
        return _accept(Land(), reason=reason)

    def on_failsafe(self, reason: str) -> Decision:
        """Offboard refused or lost, autopilot link lost, or the watchdog braked and held.

        We stop commanding and leave the vehicle to the autopilot; only a command re-enters.
        """
        if self.state in (State.IDLE, State.LANDING, State.FAILSAFE):
            self.last_reason = reason
            return _refuse(f"failsafe noted in {self.state}")
        self.state = State.FAILSAFE
        self.last_reason = reason
        return _accept(StopCommanding(), reason=reason)

    def on_started_airborne(self) -> Decision:
        """The agent (re)started and found its vehicle in the air (a restarted process):
        we do not command it; the autopilot's failsafe holds it, and only a command (hold,
        land, goto, swarm on, resume) takes it back."""
        if self.state is not State.IDLE:
            return _refuse(f"start in the air noted in {self.state}")
        self.state = State.FAILSAFE
        self.last_reason = STARTED_AIRBORNE
        return _accept(reason=STARTED_AIRBORNE)

    def on_link_lost(self) -> Decision:
        """The autopilot link is gone: stop commanding (failsafe); landing stays landing."""
        self.link_up = False
        self.last_reason = LINK_LOST
        if self.state in (State.TAKING_OFF, State.HOLD, State.GOTO, State.SWARM):
            self.state = State.FAILSAFE
            return _accept(StopCommanding(), reason=LINK_LOST)
        return _refuse(f"link loss noted in {self.state}")

    def on_link_regained(self, in_air: bool) -> Decision:
        """The link is back, and the vehicle's fresh telemetry says where it is."""
        self.link_up = True
        if not in_air:
            self.last_reason = LINK_BACK_GROUND
            if self.state is State.IDLE:
                return _accept(reason=LINK_BACK_GROUND)
            self.state = State.IDLE
            self.has_target = False
            self.speed_on = False
            return _accept(StopCommanding(), reason=LINK_BACK_GROUND)
        if self.state is State.LANDING:
            self.last_reason = LINK_BACK_LANDING
            return _accept(Land(), reason=LINK_BACK_LANDING)
        self.state = State.HOLD
        self.last_reason = LINK_BACK_AIRBORNE
        return _accept(Hold(), reason=LINK_BACK_AIRBORNE)

    def on_duplicate_id(self, reason: str) -> Decision:
        """Another process flies with our id: hold if commanding (landing keeps landing)."""
        first = not self.duplicate
        self.duplicate = reason
        if self.state in (State.TAKING_OFF, State.GOTO, State.SWARM):
            self.state = State.HOLD
            self.last_reason = reason
            return _accept(Hold(), reason=reason)
        if first:
            self.last_reason = reason
        return _refuse(f"duplicate id noted in {self.state}")

    def on_revoked(self, reason: str) -> Decision:
        """Our own certificate is revoked: the other agents no longer see us, so leave the
        swarm's airspace straight down (land; landing keeps landing) and fly no more."""
        self.revoked = reason
        self.last_reason = reason
        if self.state in (State.TAKING_OFF, State.HOLD, State.GOTO, State.SWARM, State.FAILSAFE):
            self.state = State.LANDING
            return _accept(Land(), reason=reason)
        return _refuse(f"revocation noted in {self.state}")

    def may_exit(self, armed: bool) -> bool:
        """Whether the agent may end its process now: on the ground and disarmed only."""
        return self.state is State.IDLE and not armed


__all__ = [
    "AIRBORNE", "FLYING_KINDS", "LINK_BACK_AIRBORNE", "LINK_BACK_GROUND", "LINK_BACK_LANDING",
    "LINK_LOST", "PASSIVE_KINDS", "STARTED_AIRBORNE", "SWARM_KINDS", "Decision", "Effect",
    "Goto", "Hold", "Land", "Lifecycle", "Release", "Request", "SetDirection", "SetSpeed",
    "SetTarget", "State", "StopCommanding", "SwarmOff", "SwarmOn", "Takeoff", "TargetHere",
    "Vec3",
]
