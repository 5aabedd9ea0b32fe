"""Steps 3 and 4 of a control tick: what the vehicle did and the safety checks, as
lifecycle events.

What the vehicle did: the autopilot link lost or back (`autopilot_link`), airborne,
landed, offboard confirmed or lost (`vehicle_events`), the watchdog's trip (it braked and
holds). Safety: another process flying with our id, our own key revoked, and in the air
`safety.airborne_verdict` (ground station silent, own position stale or invalid,
geofence, the agent's own hard limits). Each decision is noted (`note`: the loop's
`last_error`; an event in the log) and, when accepted, its effects go to the
`EffectRunner`; an effect the vehicle refused comes back here (`vehicle_refused`). Times
are the host's monotonic s.
"""

from __future__ import annotations

from collections.abc import Callable

from visswarm_fly.agent.autopilot_port import AutopilotPort
from visswarm_fly.agent.effects import EffectRunner
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.agent.vehicle_events import VehicleEvent, vehicle_event
from visswarm_fly.decisions import lifecycle as lc
from visswarm_fly.decisions.autopilot_link import AutopilotLink, LinkChange
from visswarm_fly.decisions.effects import VehicleEffect
from visswarm_fly.decisions.safety import Reaction, airborne_verdict
from visswarm_fly.decisions.setpoint_authority import lifecycle_commands
from visswarm_fly.fadar.exchange import FadarExchange
from visswarm_fly.mission.physical import HardLimits
from visswarm_fly.mission.schema import FlightConfig
from visswarm_fly.security.revocations import RevocationFeed


class LifecycleEvents:
    """One vehicle snapshot a tick into lifecycle events (`vehicle_events`, then
    `safety_events`); `flight()` is the current mission's flight settings,
    `ground_last_heard()` the monotonic s the ground station was last heard, `note(text)`
    sets the loop's `last_error`."""

    def __init__(
        self,
        agent_id: int,
        life: lc.Lifecycle,
        vehicle: AutopilotPort,
        runner: EffectRunner,
        exchange: FadarExchange,
        link: AutopilotLink,
        log: RunLog,
        flight: Callable[[], FlightConfig],
        ground_last_heard: Callable[[], float],
        note: Callable[[str], None],
        limits: HardLimits,
        revocations: RevocationFeed | None,
    ) -> None:
        self.id = agent_id
        self.life = life
        self.runner = runner
        self.exchange = exchange
        self.link = link
        self.log = log
        self.flight = flight
        self.ground_last_heard = ground_last_heard
        self.note = note
        self.limits = limits  # the agent's own bounds (--max-radius, --max-altitude)
        self.revocations = revocations  # the ground's revocation lists (secure mode)
        self.authority = vehicle.authority  # who commands; the watchdog's trip noted there

    def decided(self, what: str, decision: lc.Decision, reason: str, **facts: object) -> None:
        """Note an event's reason and carry out the decision's effects, if accepted."""
        self.note(reason)
        self.log.event(what, reason=reason, accepted=decision.accepted,
                       state=str(self.life.state), **facts)
        if decision.accepted:
            self.runner.apply(decision.effects)

    def failsafe(self, reason: str) -> None:
        self.decided("failsafe", self.life.on_failsafe(reason), reason)

    def vehicle_refused(self, effect: VehicleEffect, reason: str) -> None:
        """The vehicle refused `effect` (the `EffectRunner` says why)."""
        self.note(reason)
        self.log.event("vehicle_error", effect=type(effect).__name__, error=reason)
        if isinstance(effect, lc.Takeoff):
            self.life.on_takeoff_failed(reason)
        elif isinstance(effect, lc.Goto | lc.SwarmOn):
            self.failsafe(f"offboard refused: {reason}")

    def note_watchdog(self, stalled: float) -> None:
        """Called from the watchdog thread after it braked and held (`stalled` s)."""
        self.authority.watchdog_reports(stalled)

    def vehicle_events(self, s: VehicleSnapshot, now: float) -> None:
        """What the vehicle did since the last tick (snapshot `s` at `now`)."""
        change = self.link.update(now, s.connected, s.telemetry_stamp)
        if change is LinkChange.LOST:
            self.decided("link_lost", self.life.on_link_lost(), lc.LINK_LOST)
        elif change is LinkChange.REGAINED:
            decision = self.life.on_link_regained(s.in_air)
            self.decided("link_back", decision, decision.reason, in_air=s.in_air,
                         armed=s.armed, mode=s.flight_mode)
        if not self.link.up:
            return  # the snapshot is stale: nothing else is decided from it
        authority = self.authority.current
        if authority.watchdog_took_over:
            self._watchdog_tripped()
            return
        r = self.runner
        event = vehicle_event(self.life.state, s, r.takeoff_altitude, authority)
        if event is VehicleEvent.AIRBORNE:
            self.life.on_airborne()
            self.log.event("airborne", altitude=s.relative_alt)
        elif event is VehicleEvent.LANDED:
            r.stop_commanding()
            self.life.on_landed()
            self.log.event("landed")
        elif event is VehicleEvent.OFFBOARD_CONFIRMED:
            self.authority.offboard_reported()
        elif event is VehicleEvent.OFFBOARD_LOST:
            self.failsafe(f"offboard lost: flight mode {s.flight_mode}")

    def _watchdog_tripped(self) -> None:
        # The watchdog braked (and holds, or is about to): it owns the vehicle now, so no
        # Hold effect from here — that would cut the braking short.
        stalled = self.authority.take_trip()
        self.runner.stop_commanding()
        reason = "control loop stalled: watchdog braked and held"
        if stalled is not None:
            reason = f"control loop stalled {stalled:.2f} s: watchdog braked and held"
        decision = self.life.on_safety_hold(reason)
        if decision.accepted or stalled is not None:
            self.note(reason)
            watchdog = self.runner.watchdog
            stack = watchdog.last_stack if watchdog is not None else ""
            where = {"stack": stack} if stack else {}  # the stalled thread's frames
            self.log.event("watchdog", reason=reason, accepted=decision.accepted, **where)

    def safety_events(self, s: VehicleSnapshot, now: float) -> None:
        """The safety checks on snapshot `s` at `now`."""
        if self.exchange.duplicate_id and not self.life.duplicate:
            reason = f"another process flies with id {self.id}"
            self.decided("duplicate_id", self.life.on_duplicate_id(reason), reason)
        own = self.revocations.own_revoked if self.revocations is not None else ""
        if own and not self.life.revoked:
            self.decided("revoked", self.life.on_revoked(own), own)
        if not self.life.airborne:
            return
        commanding = lifecycle_commands(self.life.state)
        verdict = airborne_verdict(now, commanding, self.ground_last_heard(),
                                   s.position_stamp, s.position, self.flight(),
                                   self.limits)
        if verdict.reaction is Reaction.LAND:
            decision = self.life.on_safety_land(verdict.reason)
        elif verdict.reaction is Reaction.HOLD:
            decision = self.life.on_safety_hold(verdict.reason)
        else:
            return
        if decision.accepted:
            self.decided("safety", decision, verdict.reason)


__all__ = ["LifecycleEvents"]
