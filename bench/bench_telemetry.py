"""The onboard agent's autopilot-telemetry path alone: CPU of one `agent.vehicle.Vehicle`
connected to a fresh SITL stub vehicle, on the ground, for `--seconds`, with the callbacks
of each MAVSDK stream counted (per second).

    .venv/bin/python bench/bench_telemetry.py [--rounds 3] [--seconds 20] [--tree OLD_TREE]

With `--tree`, each round measures the tree given and then this one, alternately (each in
a fresh interpreter whose working directory and PYTHONPATH are that tree), so that a change
to the telemetry path is measured against the old code in one run on a shared machine.
Every measurement gets its own SITL process (the stub keeps the message rates a previous
client asked for). Prints the process's CPU (% of one core, user + system) per run.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
PORT = 15400


async def measure(port: int, seconds: float) -> None:
    """Run in the measured tree: connect, settle 3 s, measure, print one line."""
    import visswarm_fly.agent.vehicle as vehicle_module
    from visswarm_fly.agent.setpoints import Limits
    from visswarm_fly.mission.schema import Origin

    counts: collections.Counter[str] = collections.Counter()

    def counting(plugin: object) -> None:
        for name in [n for n in dir(plugin) if n.startswith("subscribe_")]:
            real: Callable[..., object] = getattr(plugin, name)

            def wrapped(
                callback: Callable[[object, object], object], user: object = None,
                _real: Callable[..., object] = real, _n: str = name,
            ) -> object:
                return _real(lambda data, u, _cb=callback: (counts.update([_n]), _cb(data, u)))

            setattr(plugin, name, wrapped)

    # The class whose method subscribes the MAVSDK streams, and that method counting them.
    owner: type
    counting_subscribe: Callable[..., None]
    if hasattr(vehicle_module.Vehicle, "_subscribe"):  # a tree before agent/telemetry.py
        owner, name = vehicle_module.Vehicle, "_subscribe"
        before: Callable[..., object] = getattr(owner, name)

        def counting_vehicle_subscribe(self: vehicle_module.Vehicle, *args: object) -> None:
            counting(self.telemetry)
            before(self, *args)

        counting_subscribe = counting_vehicle_subscribe
    else:
        import visswarm_fly.agent.telemetry as telemetry_module

        owner, name = telemetry_module.VehicleTelemetry, "subscribe"
        subscribe: Callable[..., object] = getattr(owner, name)

        def counting_telemetry_subscribe(
            self: telemetry_module.VehicleTelemetry, *args: object
        ) -> None:
            counting(args[0])  # the Telemetry plugin
            subscribe(self, *args)

        counting_subscribe = counting_telemetry_subscribe

    setattr(owner, name, counting_subscribe)
    v = vehicle_module.Vehicle(f"udpin://127.0.0.1:{port}", Origin(), Limits(2.0, 2.0))
    await v.connect(30.0)
    await asyncio.sleep(3.0)
    counts.clear()
    c0, t0 = os.times(), time.monotonic()
    await asyncio.sleep(seconds)
    c1, t1 = os.times(), time.monotonic()
    cpu = (c1.user - c0.user + c1.system - c0.system) / (t1 - t0) * 100.0
    rates = {k.removeprefix("subscribe_"): round(n / (t1 - t0), 1)
             for k, n in sorted(counts.items()) if n / (t1 - t0) > 2.0}
    print(f"cpu {cpu:.2f} callbacks/s {rates}", flush=True)
    v.close()


def one_run(tree: Path, seconds: float) -> tuple[float, str]:
    sitl = subprocess.Popen(
        [sys.executable, "-m", "visswarm_fly.cli", "sitl", "--count", "1",
         "--base-port", str(PORT)],
        cwd=HERE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(3.0)
        env = {**os.environ, "PYTHONPATH": str(tree)}
        out = subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), "--measure", str(seconds)],
            cwd=tree, env=env, capture_output=True, text=True, timeout=seconds + 60.0,
        ).stdout
    finally:
        sitl.terminate()
        sitl.wait(10.0)
    line = next((x for x in out.splitlines() if x.startswith("cpu ")), "cpu nan (no answer)")
    return float(line.split()[1]), line


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--tree", type=Path, default=None, help="the old code, measured first")
    parser.add_argument("--measure", type=float, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.measure is not None:
        asyncio.run(measure(PORT, args.measure))
        return 0
    trees = ([args.tree.resolve()] if args.tree else []) + [HERE]
    figures: dict[Path, list[float]] = {tree: [] for tree in trees}
    for round_ in range(1, args.rounds + 1):
        for tree in trees:
            cpu, line = one_run(tree, args.seconds)
            figures[tree].append(cpu)
            print(f"round {round_} {tree}: {line}", flush=True)
    for tree, cpus in figures.items():
        print(f"{tree}: median {statistics.median(cpus):.2f} % of a core ({cpus})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
