"""Carrying out the lifecycle's effects: the swarm controller at once, the autopilot in turn.

`EffectRunner.apply()` does the immediate part of each effect (targets, release, speed,
stopping our setpoints) on the event loop; what has to wait for the autopilot (arm, take
off, hold, land, offboard) goes into a queue that `run()` works through one at a time, so
the control loop never waits for an ACK. A refusal or a timeout of the autopilot comes
back as a `VehicleError` and is handed to `on_refused`; nothing here ends the agent.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

import numpy as np

from visswarm_fly.agent.autopilot_port import AutopilotPort
from visswarm_fly.agent.mavsdk_calls import VehicleError
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.agent.swarm_step import SwarmStep
from visswarm_fly.agent.watchdog import Watchdog
from visswarm_fly.decisions import lifecycle as lc

Vec3 = tuple[float, float, float]
VehicleEffect = lc.Takeoff | lc.Hold | lc.Land | lc.Goto | lc.SwarmOn | lc.StopCommanding


class EffectRunner:
    """Who commands the vehicle (`commanding`) and the queue of effects for the autopilot."""

    def __init__(
        self,
        vehicle: AutopilotPort,
        swarm: SwarmStep,
        life: lc.Lifecycle,
        log: RunLog,
        on_refused: Callable[[VehicleEffect, str], None],
        takeoff_altitude: float = 0.0,
    ) -> None:
        self.vehicle = vehicle
        self.swarm = swarm  # replaced by the control loop when a new mission arrives
        self.life = life
        self.log = log
        self.on_refused = on_refused
        self.watchdog: Watchdog | None = None
        self.queue: asyncio.Queue[VehicleEffect] = asyncio.Queue()
        self.commanding = False  # the loop sends setpoints (goto or swarm)
        self.offboard_confirmed = False  # the autopilot reported OFFBOARD since we entered it
        self.goto_ned: Vec3 | None = None  # the go-to target in the autopilot's local NED, m
        self.takeoff_altitude = takeoff_altitude  # m above home, of the last take-off
        self.started_unplaced = False  # the last swarm on found no own position

    # ------------------------------------------------------------------ immediate part

    def apply(self, effects: tuple[lc.Effect, ...]) -> None:
        """The immediate part of each effect here; the autopilot part goes to `run()`."""
        for effect in effects:
            if isinstance(effect, lc.SetTarget):
                self.swarm.set_target(effect.position)
            elif isinstance(effect, lc.TargetHere):
                self._target_here()
            elif isinstance(effect, lc.SetDirection):
                self.swarm.set_direction(effect.direction)
            elif isinstance(effect, lc.Release):
                self.swarm.release()
            elif isinstance(effect, lc.SetSpeed):
                self.swarm.set_speed(effect.on, effect.target)
            elif isinstance(effect, lc.SwarmOff):
                self.stop_commanding()
            elif isinstance(effect, lc.SwarmOn):
                self._prepare_swarm(effect)
                self.queue.put_nowait(effect)
            else:
                if isinstance(effect, lc.Hold | lc.Land | lc.StopCommanding | lc.Goto):
                    self.stop_commanding()
                if isinstance(effect, lc.Takeoff):
                    self.takeoff_altitude = effect.altitude
                self.queue.put_nowait(effect)

    def _prepare_swarm(self, effect: lc.SwarmOn) -> None:
        self.goto_ned = None
        if effect.resume:
            return  # the target, direction or follower role stays as it was
        self.started_unplaced = self.vehicle.snapshot().position is None  # `run()` refuses
        self.swarm.start()  # fresh, no target: a follower until a command gives one

    def _target_here(self) -> None:
        """Target := where we are now; with no own position, no target (a follower)."""
        position = self.vehicle.snapshot().position
        if position is None:
            self.log.event("error", where="effects", error="target here: own position unknown")
            self.swarm.release()
            return
        x, y, z = (float(c) for c in position)
        self.swarm.set_target((x, y, z))

    def stop_commanding(self) -> None:
        self.commanding = False
        self.offboard_confirmed = False
        if self.watchdog is not None:
            self.watchdog.disarm()
        self.swarm.stop()

    # ------------------------------------------------------------------ autopilot part

    async def run(self) -> None:
        """Carry out queued effects one after another, for ever; never raises."""
        while True:
            effect = await self.queue.get()
            try:
                await self._carry_out(effect)
            except VehicleError as error:
                self.on_refused(effect, str(error))
            except Exception as error:  # a bug must not end an agent in the air
                self.log.event("error", where="effects", error=repr(error))
                self.on_refused(effect, f"{type(effect).__name__}: {error!r}"[:200])

    async def _carry_out(self, effect: VehicleEffect) -> None:
        v = self.vehicle
        self.log.event("effect", effect=type(effect).__name__, state=str(self.life.state))
        if isinstance(effect, lc.Takeoff):
            await v.takeoff(effect.altitude)
        elif isinstance(effect, lc.Hold):
            await v.hold()
        elif isinstance(effect, lc.Land):
            await v.land()
        elif isinstance(effect, lc.StopCommanding):
            v.release_setpoints()
        elif isinstance(effect, lc.Goto):
            target = v.local_ned_of(effect.position)
            if target is None:
                raise VehicleError("goto: own position unknown")
            self.goto_ned = target
            await self._enter_offboard(lambda: v.command_position_ned(target))
        elif isinstance(effect, lc.SwarmOn):
            # Not "target is None": a release right after swarm on (a mission's followers
            # at t = 0) arrives before this runs and must not fail it.
            if v.snapshot().position is None or (not effect.resume and self.started_unplaced):
                raise VehicleError("swarm on: own position unknown")
            if effect.resume:
                self.swarm.resume()
            await self._enter_offboard(lambda: v.command_acceleration(np.zeros(3), 0.0))
            swarming = self.commanding and self.life.state is lc.State.SWARM
            if self.watchdog is not None and swarming:
                self.watchdog.arm()

    async def _enter_offboard(self, first_setpoint: Callable[[], bool]) -> None:
        self.vehicle.take_setpoints()
        first_setpoint()
        self.commanding = True
        if self.vehicle.snapshot().flight_mode != "OFFBOARD":
            self.offboard_confirmed = False
            for _ in range(3):  # PX4 wants a setpoint stream before the switch
                first_setpoint()
                await asyncio.sleep(0.05)
            await self.vehicle.enter_offboard()
