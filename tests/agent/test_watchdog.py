"""The watchdog: brakes then holds a stalled loop, stays quiet while ticked or disarmed.

Its decisions (`Watchdog.check`, the braking at 20 Hz for `brake_time`, then the hold and
the report) on virtual time, through the rehearsal's watchdog on an event loop; and once
on its real thread, with a real blocking pause of the thread that ticks it (generous
bounds: the thread's own timing is the subject, on a busy machine)."""

from __future__ import annotations

import itertools
import threading
import time

import pytest

from visswarm_fly.agent.watchdog import BRAKE_RESEND_PERIOD, Watchdog
from visswarm_fly.rehearsal.loop_watchdog import LoopWatchdog
from visswarm_fly.rehearsal.virtual_loop import World

STALL, BRAKE = 0.1, 0.3  # s


class Recorder:
    """Records what the watchdog asked for, and when (on `clock`)."""

    def __init__(self, clock: object = time.monotonic) -> None:
        self.clock = clock
        self.events: list[tuple[str, float]] = []
        self.lock = threading.Lock()
        self.tripped = threading.Event()
        self.stalled = 0.0

    def brake(self) -> None:
        with self.lock:
            self.events.append(("brake", self.clock()))  # type: ignore[operator]

    def hold(self) -> None:
        with self.lock:
            self.events.append(("hold", self.clock()))  # type: ignore[operator]

    def on_trip(self, stalled: float) -> None:
        self.stalled = stalled
        self.tripped.set()


def _virtual(stall: float = STALL, brake: float = BRAKE) -> tuple[World, LoopWatchdog, Recorder]:
    world = World()
    rec = Recorder(world.clock.monotonic)
    dog = LoopWatchdog(stall, brake, rec.brake, rec.hold, rec.on_trip, clock=world.clock.monotonic)
    node = world.node("agent")
    node.call_soon(dog.start)
    return world, dog, rec


def test_stalled_loop_brakes_for_brake_time_then_holds() -> None:
    world, dog, rec = _virtual()
    dog.arm()  # at world time 0; no tick after it: the loop has stalled
    world.run(until=2.0)
    world.close()
    kinds = [k for k, _ in rec.events]
    assert kinds[-1] == "hold" and kinds.count("hold") == 1
    brakes = [t for k, t in rec.events if k == "brake"]
    # the first look past stall_timeout (looks every stall_timeout / 4), then 20 Hz
    assert STALL < brakes[0] <= STALL + STALL / 4 + 1e-9, brakes[0]
    # 20 Hz for brake_time (one more when the sum of the periods rounds just below it)
    resends = round(BRAKE / BRAKE_RESEND_PERIOD)
    assert resends <= len(brakes) <= resends + 1, brakes
    gaps = [b - a for a, b in itertools.pairwise(brakes)]
    assert all(g == pytest.approx(BRAKE_RESEND_PERIOD, abs=1e-9) for g in gaps), gaps
    braked = rec.events[-1][1] - brakes[0]
    assert BRAKE <= braked + 1e-9 <= BRAKE + BRAKE_RESEND_PERIOD + 1e-9, braked
    assert rec.stalled > STALL and dog.trips == 1 and not dog.armed


def test_ticking_loop_never_trips() -> None:
    world, dog, rec = _virtual()
    node = world.node("loop")

    async def ticking() -> None:
        import asyncio

        while True:
            dog.tick()
            await asyncio.sleep(STALL * 0.9)  # a slow loop, never silent past the timeout

    dog.arm()
    node.create_task(ticking())
    world.run(until=60.0)
    world.close()
    assert rec.events == [] and dog.trips == 0 and dog.armed


def test_disarmed_watchdog_never_trips() -> None:
    world, dog, rec = _virtual()
    world.run(until=0.4)
    dog.arm()
    dog.disarm()
    world.run(until=60.0)
    world.close()
    assert rec.events == [] and dog.trips == 0


def test_failing_vehicle_calls_are_noted_and_hold_still_tried() -> None:
    world = World()
    calls: list[str] = []

    def brake() -> None:
        calls.append("brake")
        raise RuntimeError("link gone")

    dog = LoopWatchdog(0.05, 0.1, brake, lambda: calls.append("hold"), None,
                       clock=world.clock.monotonic)
    world.node("agent").call_soon(dog.start)
    dog.arm()
    world.run(until=1.0)
    world.close()
    assert calls[-1] == "hold" and "brake" in calls
    assert any("link gone" in e for e in dog.errors)


def a_blocking_call_in_the_loop() -> None:
    time.sleep(1.0)


@pytest.mark.integration
def test_the_thread_brakes_a_blocked_loop_then_holds_and_says_where_it_was() -> None:
    rec = Recorder()
    dog = Watchdog(STALL, BRAKE, rec.brake, rec.hold, rec.on_trip)
    dog.start()
    try:
        dog.arm()
        dog.tick()  # this thread is the loop's
        stalled_at = time.monotonic()
        a_blocking_call_in_the_loop()  # no ticks: a real blocking pause in this thread
        assert rec.tripped.wait(10.0)
    finally:
        dog.stop()
    # where the loop was stuck, for the run log
    assert "a_blocking_call_in_the_loop" in dog.last_stack, dog.last_stack
    kinds = [k for k, _ in rec.events]
    assert kinds[-1] == "hold" and kinds.count("hold") == 1
    brakes = [t for k, t in rec.events if k == "brake"]
    assert len(brakes) >= 2  # re-sent during brake_time (20 Hz on a quiet machine)
    assert brakes[0] - stalled_at >= STALL
    assert rec.events[-1][1] - brakes[0] >= BRAKE - BRAKE_RESEND_PERIOD
    assert rec.stalled > STALL and dog.trips == 1 and not dog.armed
