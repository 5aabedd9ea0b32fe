"""Fault flights side by side: each test names a `FaultCase`; the session flies them all.

Real-time flights mostly wait, so `FlightPool` flies up to `VISSWARM_FAULT_FLIGHTS`
(default 2: two cores, seven processes a flight) of them at once, each on its own free
ports and in its own directory, and each test waits for its own result. A case = a
`FlightPlan` (how the flight is set up) and an `inject` function, called once the swarm
is on, that puts the fault in, watches the reaction and returns what it saw; the test
then asserts on that and on the `FlightReport` every fault flight gets.

A case whose checks a starved machine can fail on its own (a loop that the machine, not
the fault, stalled past `stall_timeout`; a figure of the swarm's motion) names a
`starved` check (tests/machine.py): a flight it finds starved flies again, once, in a
fresh directory, and the printed line says why.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tests.faults.flight import FaultFlight, FlightPlan, FlightReport, fault_mission

Inject = Callable[[FaultFlight, float], dict[str, Any]]


@dataclass(frozen=True)
class FaultCase:
    plan: FlightPlan
    inject: Inject  # (flight, monotonic time the swarm went on) -> what it saw
    finish_timeout: float = 150.0
    # (the flight's directory) -> why the machine, not the software, decided the flight
    # ("" = it did not): such a flight flies again (None: never)
    starved: Callable[[Path], str] | None = None
    retries: int = 1


@dataclass
class FaultResult:
    report: FlightReport
    seen: dict[str, Any] = field(default_factory=dict)
    took: float = 0.0  # s, wall time of the whole flight
    again: list[str] = field(default_factory=list)  # why earlier attempts were flown again


def fly(case: FaultCase, root: Path,
        once: Callable[[FaultCase, Path], FaultResult] | None = None) -> FaultResult:
    """Fly one case (`once`: `fly_once`), again (up to `case.retries` times, in
    `<root>-again-<n>`) while `case.starved` finds that the machine starved it: the last
    attempt's result or error is the case's."""
    once = once or fly_once
    again: list[str] = []
    for attempt in range(1 + (case.retries if case.starved is not None else 0)):
        out = root if attempt == 0 else root.with_name(f"{root.name}-again-{attempt}")
        last = attempt == case.retries or case.starved is None
        try:
            result = once(case, out)
        except AssertionError:
            why = case.starved(out) if case.starved is not None else ""
            if last or not why:
                raise
        else:
            why = case.starved(out) if case.starved is not None else ""
            if last or not why:
                result.again = again
                return result
        again.append(why)
        print(f"fault flight {case.plan.name}: the machine starved it ({why}): again", flush=True)
    raise AssertionError("unreachable")


def fly_once(case: FaultCase, root: Path) -> FaultResult:
    """Fly one case; processes are stopped whatever happens (the inject's error re-raised)."""
    started = time.monotonic()
    flight = FaultFlight(root, case.plan)
    try:
        flight.start()
        swarm_on = flight.wait_swarming()
        try:
            seen = case.inject(flight, swarm_on)
        except AssertionError as error:
            raise AssertionError(f"{error} (logs: {flight.logs})") from error
        report = flight.finish(case.finish_timeout)
    finally:
        flight.close()
    return FaultResult(report, seen, time.monotonic() - started)


def warm_up(root: Path) -> None:
    """Compile the core's Numba kernels once (on-disk cache) before any agent swarms: a
    cold cache stalls the first agent's loop for seconds at `swarm on`."""
    root.mkdir(parents=True, exist_ok=True)
    mission = root / "warm-up.yaml"
    mission.write_text(yaml.safe_dump(fault_mission(3, "warm-up")), encoding="utf-8")
    subprocess.run([sys.executable, "-m", "visswarm_fly.cli", "sim", str(mission),
                    "--duration", "1", "--out", str(root / "warm-up")],
                   capture_output=True, timeout=300, check=True)  # fmt: skip


class FlightPool:
    """Flies the cases given to `submit` on a few threads; `result` waits for one."""

    def __init__(self, root: Path, workers: int | None = None) -> None:
        self.root = root
        workers = workers or int(os.environ.get("VISSWARM_FAULT_FLIGHTS", "2"))
        self._pool = ThreadPoolExecutor(max_workers=max(1, workers),
                                        thread_name_prefix="fault-flight")
        self._futures: dict[str, Future[FaultResult]] = {}
        self.started = time.monotonic()

    def submit(self, case: FaultCase) -> None:
        if case.plan.name not in self._futures:
            self._futures[case.plan.name] = self._pool.submit(fly, case, self.root / case.plan.name)

    def result(self, case: FaultCase) -> FaultResult:
        self.submit(case)
        return self._futures[case.plan.name].result()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
