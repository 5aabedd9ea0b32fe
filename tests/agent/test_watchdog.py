"""The watchdog thread: brakes then holds a stalled loop, stays quiet while ticked or disarmed."""

from __future__ import annotations

import threading
import time

from visswarm_fly.agent.watchdog import Watchdog


class Recorder:
    """Records what the watchdog asked for, from its own thread."""

    def __init__(self) -> None:
        self.events: list[tuple[str, float]] = []
        self.lock = threading.Lock()
        self.tripped = threading.Event()

    def brake(self) -> None:
        with self.lock:
            self.events.append(("brake", time.monotonic()))

    def hold(self) -> None:
        with self.lock:
            self.events.append(("hold", time.monotonic()))

    def on_trip(self, stalled: float) -> None:
        self.stalled = stalled
        self.tripped.set()


def make(rec: Recorder, stall: float = 0.1, brake: float = 0.3) -> Watchdog:
    return Watchdog(stall, brake, rec.brake, rec.hold, rec.on_trip)


def test_stalled_loop_brakes_for_brake_time_then_holds() -> None:
    rec = Recorder()
    dog = make(rec)
    dog.start()
    try:
        dog.arm()
        stalled_at = time.monotonic()
        time.sleep(1.0)  # the "loop" blocks: no ticks (a real blocking pause in this thread)
        assert rec.tripped.wait(2.0)
    finally:
        dog.stop()
    kinds = [k for k, _ in rec.events]
    assert kinds[-1] == "hold" and kinds.count("hold") == 1
    brakes = [t for k, t in rec.events if k == "brake"]
    assert len(brakes) >= 4  # re-sent at 20 Hz during brake_time
    assert brakes[0] - stalled_at >= 0.1
    hold_t = rec.events[-1][1]
    assert hold_t - brakes[0] >= 0.3 - 0.02
    assert rec.stalled > 0.1 and dog.trips == 1 and not dog.armed


def test_ticking_loop_never_trips() -> None:
    rec = Recorder()
    dog = make(rec)
    dog.start()
    try:
        dog.arm()
        end = time.monotonic() + 0.6
        while time.monotonic() < end:
            dog.tick()
            time.sleep(0.02)
    finally:
        dog.stop()
    assert rec.events == [] and dog.trips == 0


def test_disarmed_watchdog_never_trips() -> None:
    rec = Recorder()
    dog = make(rec)
    dog.start()
    try:
        time.sleep(0.4)
        dog.arm()
        dog.disarm()
        time.sleep(0.4)
    finally:
        dog.stop()
    assert rec.events == []


def test_failing_vehicle_calls_are_noted_and_hold_still_tried() -> None:
    calls: list[str] = []

    def brake() -> None:
        calls.append("brake")
        raise RuntimeError("link gone")

    done = threading.Event()
    dog = Watchdog(0.05, 0.1, brake, lambda: calls.append("hold"), lambda s: done.set())
    dog.start()
    try:
        dog.arm()
        assert done.wait(2.0)
    finally:
        dog.stop()
    assert calls[-1] == "hold" and "brake" in calls
    assert any("link gone" in e for e in dog.errors)
