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
from visswarm_fly.decisions import effects as ef
from visswarm_fly.decisions import lifecycle as lc
from visswarm_fly.decisions.effects import VehicleEffect, dispatch, dispatch_vehicle

Vec3 = tuple[float, float, float]


class EffectRunner:
    """The queue of effects for the autopilot, and the changes of who commands the vehicle
    (`authority`, the vehicle's: the loop takes the stream, commands, stops)."""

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
        self.authority = vehicle.authority
        self.swarm = swarm  # replaced by the control loop when a new mission arrives
        self.life = life
        self.log = log
        self.on_refused = on_refused
        self.watchdog: Watchdog | None = None
        self.queue: asyncio.Queue[VehicleEffect] = asyncio.Queue()
        self.goto_ned: Vec3 | None = None  # the go-to target in the autopilot's local NED, m
        self.takeoff_altitude = takeoff_altitude  # m above home, of the last take-off
        self.started_unplaced = False  # the last swarm on found no own position

    # ------------------------------------------------------------------ immediate part

    def apply(self, effects: tuple[lc.Effect, ...]) -> None:
        """The immediate part of each effect here; the autopilot part goes to `run()`."""
        immediate = _ImmediatePart(self)
        for effect in effects:
            dispatch(effect, immediate)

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
        self.authority.loop_stops()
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
        self.log.event("effect", effect=type(effect).__name__, state=str(self.life.state))
        await dispatch_vehicle(effect, _AutopilotPart(self))

    async def _enter_offboard(self, first_setpoint: Callable[[], bool]) -> None:
        self.authority.loop_takes_stream()
        first_setpoint()
        self.authority.loop_commands()
        if self.vehicle.snapshot().flight_mode != "OFFBOARD":
            self.authority.offboard_requested()
            for _ in range(3):  # PX4 wants a setpoint stream before the switch
                first_setpoint()
                await asyncio.sleep(0.05)
            await self.vehicle.enter_offboard()


class _ImmediatePart:
    """`EffectRunner.apply`'s handler: the swarm controller and who commands, at once; an
    effect the autopilot must carry out is queued for `EffectRunner.run`."""

    def __init__(self, runner: EffectRunner) -> None:
        self.runner = runner

    def set_target(self, effect: ef.SetTarget) -> None:
        self.runner.swarm.set_target(effect.position)

    def target_here(self, effect: ef.TargetHere) -> None:
        self.runner._target_here()

    def set_direction(self, effect: ef.SetDirection) -> None:
        self.runner.swarm.set_direction(effect.direction)

    def release(self, effect: ef.Release) -> None:
        self.runner.swarm.release()

    def set_speed(self, effect: ef.SetSpeed) -> None:
        self.runner.swarm.set_speed(effect.on, effect.target)

    def swarm_off(self, effect: ef.SwarmOff) -> None:
        self.runner.stop_commanding()

    def swarm_on(self, effect: ef.SwarmOn) -> None:
        self.runner._prepare_swarm(effect)
        self.runner.queue.put_nowait(effect)

    def takeoff(self, effect: ef.Takeoff) -> None:
        self.runner.takeoff_altitude = effect.altitude
        self.runner.queue.put_nowait(effect)

    def _stop_then_queue(self, effect: VehicleEffect) -> None:
        self.runner.stop_commanding()
        self.runner.queue.put_nowait(effect)

    def hold(self, effect: ef.Hold) -> None:
        self._stop_then_queue(effect)

    def land(self, effect: ef.Land) -> None:
        self._stop_then_queue(effect)

    def goto(self, effect: ef.Goto) -> None:
        self._stop_then_queue(effect)

    def stop_commanding(self, effect: ef.StopCommanding) -> None:
        self._stop_then_queue(effect)


class _AutopilotPart:
    """`EffectRunner.run`'s handler: what each vehicle effect asks of the autopilot."""

    def __init__(self, runner: EffectRunner) -> None:
        self.runner = runner
        self.vehicle = runner.vehicle

    async def takeoff(self, effect: ef.Takeoff) -> None:
        await self.vehicle.takeoff(effect.altitude)

    async def hold(self, effect: ef.Hold) -> None:
        await self.vehicle.hold()

    async def land(self, effect: ef.Land) -> None:
        await self.vehicle.land()

    async def stop_commanding(self, effect: ef.StopCommanding) -> None:
        self.runner.authority.release()

    async def goto(self, effect: ef.Goto) -> None:
        v = self.vehicle
        target = v.local_ned_of(effect.position)
        if target is None:
            raise VehicleError("goto: own position unknown")
        self.runner.goto_ned = target
        await self.runner._enter_offboard(lambda: v.command_position_ned(target))

    async def swarm_on(self, effect: ef.SwarmOn) -> None:
        v, r = self.vehicle, self.runner
        # Not "target is None": a release right after swarm on (a mission's followers
        # at t = 0) arrives before this runs and must not fail it.
        if v.snapshot().position is None or (not effect.resume and r.started_unplaced):
            raise VehicleError("swarm on: own position unknown")
        if effect.resume:
            r.swarm.resume()
        await r._enter_offboard(lambda: v.command_acceleration(np.zeros(3), 0.0))
        swarming = r.authority.current.swarming(r.life.state)
        if r.watchdog is not None and swarming:
            r.watchdog.arm()
