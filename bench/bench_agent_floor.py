"""The CPU floor of an onboard agent's libraries: minimal agents, one stage added at a time.

    nice .venv/bin/python bench/bench_agent_floor.py [--seconds 30] [--warmup 5] [--stages 0,1,2,3]
        [--zenoh-direct]

Each stage is a fresh process (this script, re-run with `--child --stage N`) that does only
what any agent must do, cumulatively; the stages run one after another, each with its own
SITL stub vehicle (`visswarm_fly.sitl.Fleet`, in this process: it keeps the rates a
previous client asked for) and, for stage 3, its own Zenoh peers:

  0. Python + asyncio: a loop ticking at 30 Hz (asyncio.sleep to the next deadline).
  1. + MAVSDK 4 connected as the agent is (`agent.vehicle.Vehicle.connect`: companion
     computer, `udpin://127.0.0.1:PORT`, first autopilot), the agent's subscriptions
     (`agent.telemetry.VehicleTelemetry.subscribe`: position with velocity and heading read
     from MAVSDK's cache, local NED, armed, in air, mode, battery, GPS, health, unix time,
     connection, ADS-B), its `TELEMETRY_RATES`; each callback only keeps the latest value.
  2. + a 30 Hz acceleration setpoint through the Offboard plugin, on the loop thread
     (`OffboardPluginSetpoints.acceleration`). Offboard is never started and the vehicle
     stays disarmed on the ground: MAVSDK sends each setpoint and re-sends the last at
     20 Hz as in flight (the stub ignores them); the calls' cost is what is measured.
  3. + Zenoh: one peer session as the agent's (`fadar.session`, insecure, TCP on loopback)
     joined to 4 peers (sessions in this process, each publishing a 120-byte pose at 10 Hz
     and subscribing to every pose); the child subscribes to pose/* (remote only), hands
     each sample to the loop with `loop.call_soon_threadsafe`, decodes nothing, and puts
     its own 120-byte pose at 10 Hz (the agent's publisher options). No liveliness, no
     ground station. `--zenoh-direct` runs the pose callback on Zenoh's own thread
     (`zenoh.handlers.Callback(..., indirect=False)`, unstable in zenoh-python 1.x) instead
     of the Python thread the binding puts between by default.

After the child's ready line and `--warmup` s, its CPU (user + system, /proc/<pid>/stat)
and its threads' (/proc/<pid>/task/*/stat, bench/agent_profile.py) are sampled over
`--seconds`. Printed per stage: CPU % of one core (process), split by thread group: "main"
(the asyncio loop and every Python callback it runs), "mavsdk" (the threads that appeared
while MAVSDK connected: libmavsdk names none, so Linux shows "python"), "zenoh" (those that
appeared while the session opened, and any later named one: app-*, net-*, acc-*, rx-*,
tx-*), "other" (an unnamed thread started later; the child starts no Python thread); RSS
MB at the end; the child's counts per second (ticks, positions, poses in) and the peers'
(the child's poses they received); the 1-minute load average before and after the window.
CPU times stay comparable on a busy machine; the load shows how busy it was.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mavsdk import Mavsdk, System
    from mavsdk.plugins.offboard import Offboard

    from visswarm_fly.fadar.session import ZenohSettings
    from visswarm_fly.fadar.session_port import Publisher, ReceivedSample, Session

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SWARM = "floor"
PEERS = 4
POSE = bytes(range(120))  # a pose's size on the wire (payload, before Zenoh's framing)
PORTS = (23000, 23999)  # below Linux's ephemeral ports (32768-60999)
ADDS = {0: "Python + asyncio, 30 Hz tick", 1: "+ MAVSDK telemetry, agent's rates",
        2: "+ 30 Hz offboard accel setpoint", 3: "+ Zenoh, 4 peers, 10 Hz poses"}


# ---------------------------------------------------------------------------- the child


def zenoh_settings(zen: int, me: int) -> ZenohSettings:
    """Peer `me` (1..PEERS+1) of a full mesh on loopback, no ground station."""
    from visswarm_fly.fadar.session import ZenohSettings

    return ZenohSettings(listen=(f"tcp/127.0.0.1:{zen + me}",),
                         connect=tuple(f"tcp/127.0.0.1:{zen + k}"
                                       for k in range(1, PEERS + 2) if k != me))


def connect_mavsdk(url: str, rates: list[tuple[str, float]], stage: int,
                   latest: dict[str, object], counts: Counter[str],
                   ) -> tuple[Mavsdk, Offboard | None]:
    """(Mavsdk, Offboard plugin or None) connected and subscribed as the agent does."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.offboard import Offboard
    from mavsdk.plugins.telemetry import Telemetry
    from mavsdk.plugins.transponder import Transponder

    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER))
    mavsdk.add_any_connection_with_handle(url)
    found = threading.Event()
    systems: list[System | None] = []

    def settle(system: System | None) -> None:
        systems.append(system)
        found.set()

    handle = mavsdk.first_autopilot_async(20.0, settle)
    found.wait(25.0)
    mavsdk.cancel_first_autopilot(handle)
    if not systems or systems[0] is None:
        raise RuntimeError(f"no autopilot on {url}")
    system = systems[0]
    assert system is not None
    t = Telemetry(system)
    Action(system)  # created at connection by the agent; unused here
    offboard = Offboard(system) if stage >= 2 else None

    def keep(name: str) -> Callable[[object, object], None]:
        def callback(value: object, _user: object) -> None:
            latest[name] = value
        return callback

    def on_position(p: object, _user: object) -> None:
        try:  # the same GLOBAL_POSITION_INT's velocity and heading, from MAVSDK's cache
            velocity, heading = t.velocity_ned(), t.heading().heading_deg
        except Exception:  # the plugin closing under us (at exit): drop it, as the agent
            return
        latest.update(position=p, velocity=velocity, heading=heading)
        counts["positions"] += 1

    t.subscribe_position(on_position)
    for name in ("position_velocity_ned", "armed", "in_air", "flight_mode", "battery",
                 "gps_info", "health", "unix_epoch_time"):
        getattr(t, f"subscribe_{name}")(keep(name))
    Transponder(system).subscribe_transponder(keep("transponder"))
    system.subscribe_is_connected(keep("connected"))
    for setter, rate in rates:
        try:
            getattr(t, setter)(rate)
        except Exception as error:  # an autopilot may refuse a rate (the agent goes on too)
            print(f"{setter}({rate}): {error}", file=sys.stderr)
    return mavsdk, offboard


def task_ids() -> set[int]:
    return {int(t.name) for t in Path("/proc/self/task").iterdir()}


async def child(stage: int, mav: int, zen: int, rates: list[tuple[str, float]],
                direct: bool) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    loop.add_signal_handler(signal.SIGTERM, stop.set)
    counts: Counter[str] = Counter()
    latest: dict[str, object] = {}
    mavsdk: Mavsdk | None = None
    session: Session | None = None
    started = {"base": task_ids()}  # the threads each library started, by tid
    offboard: Offboard | None = None
    publisher: Publisher | None = None
    try:
        if stage >= 1:
            mavsdk, offboard = connect_mavsdk(f"udpin://127.0.0.1:{mav}", rates, stage,
                                              latest, counts)
            started["mavsdk"] = task_ids() - started["base"]
        if stage >= 3:
            import zenoh

            from visswarm_fly.fadar import keys
            from visswarm_fly.fadar.session import open_session

            session = opened = open_session(zenoh_settings(zen, PEERS + 1))
            publisher = opened.declare_publisher(
                keys.pose_key(SWARM, PEERS + 1), congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.INTERACTIVE_HIGH, express=True)

            def keep_pose(key: str, sample: ReceivedSample) -> None:
                latest[key] = sample.payload.to_bytes()
                counts["poses_in"] += 1

            def on_pose(sample: ReceivedSample) -> None:  # Zenoh's thread: hand over, never block
                with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                    loop.call_soon_threadsafe(keep_pose, str(sample.key_expr), sample)

            # `--zenoh-direct`: the callback on Zenoh's own thread, no Python thread between
            opened.declare_subscriber(keys.pose_all(SWARM),
                                      zenoh.handlers.Callback(on_pose, indirect=not direct),
                                       allowed_origin=zenoh.Locality.REMOTE)
            started["zenoh"] = task_ids() - started["base"] - started.get("mavsdk", set())
        if offboard is not None:
            from mavsdk.plugins.offboard import AccelerationNed
        print("ready", json.dumps({k: sorted(v) for k, v in started.items()}), flush=True)
        start = next_due = time.monotonic()
        tick = 0
        while not stop.is_set():
            next_due += 1 / 30
            await asyncio.sleep(max(0.0, next_due - time.monotonic()))
            tick += 1
            counts["ticks"] += 1
            if offboard is not None:
                offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
            if publisher is not None and tick % 3 == 0:
                publisher.put(POSE)
        elapsed = time.monotonic() - start
        print(json.dumps({k: v / elapsed for k, v in counts.items()}), flush=True)
    finally:
        if session is not None:
            session.close()
        if mavsdk is not None:
            mavsdk.destroy()


# ---------------------------------------------------------------------------- the bench


class Peers:
    """PEERS Zenoh peers (in this process): each puts a 120-byte pose at 10 Hz (staggered)
    and subscribes to pose/*, so that the child's puts are routed to someone."""

    def __init__(self, zen: int) -> None:
        import zenoh

        from visswarm_fly.fadar import keys
        from visswarm_fly.fadar.session import open_session

        self.received = 0  # the child's poses, by every peer
        self.lock = threading.Lock()
        self.sessions = [open_session(zenoh_settings(zen, k)) for k in range(1, PEERS + 1)]
        self.publishers = [s.declare_publisher(keys.pose_key(SWARM, k + 1),
                                               congestion_control=zenoh.CongestionControl.DROP)
                           for k, s in enumerate(self.sessions)]
        for s in self.sessions:
            s.declare_subscriber(keys.pose_key(SWARM, PEERS + 1), self._count)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _count(self, _sample: object) -> None:
        with self.lock:
            self.received += 1

    def _run(self) -> None:
        due = time.monotonic()
        k = 0
        while not self.stop.is_set():
            due += 0.1 / PEERS
            time.sleep(max(0.0, due - time.monotonic()))
            self.publishers[k % PEERS].put(POSE)
            k += 1

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        for s in self.sessions:
            s.close()


@dataclass(frozen=True)
class StageResult:
    """One stage's window: CPU % of one core (process, by group, by group/thread name)."""

    stage: int
    cpu: float
    groups: dict[str, float]
    names: dict[str, float]
    rss: float  # MB
    load: tuple[float, float]  # 1-min load average before, after
    rates: dict[str, float]  # the child's counts per second
    peers_in: float  # the child's poses the peers received per second


def run_stage(stage: int, seconds: float, warmup: float, direct: bool) -> StageResult:
    from agent_profile import thread_cpu
    from bench_agent import cpu_seconds, rss_mb

    from visswarm_fly.agent.telemetry import TELEMETRY_RATES
    from visswarm_fly.launch.ports import free_port_block
    from visswarm_fly.sitl import Fleet

    mav = free_port_block(41, *PORTS)
    zen = free_port_block(PEERS + 2, *PORTS)
    rates = ",".join(f"{s}={r}" for s, r in TELEMETRY_RATES)
    cmd = [sys.executable, __file__, "--child", "--stage", str(stage), "--mav", str(mav),
           "--zen", str(zen), "--rates", rates] + (["--zenoh-direct"] if direct else [])
    # The child's stderr: MAVSDK logs its Info lines there too; the others are printed.
    with Fleet(count=1, base_port=mav), tempfile.TemporaryFile("w+") as errors:
        peers = Peers(zen) if stage >= 3 else None
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=errors, text=True, cwd=ROOT)
        try:
            assert proc.stdout is not None
            ready = [""]
            while ready[:1] != ["ready"] and (line := proc.stdout.readline()):
                ready = line.split(maxsplit=1)  # skipping what MAVSDK logs to stdout
            if ready[:1] != ["ready"]:
                raise RuntimeError(f"stage {stage}: the child did not start")
            started = {k: set(v) for k, v in json.loads(ready[1]).items()}
            time.sleep(warmup)
            load0 = os.getloadavg()[0]
            received0 = peers.received if peers else 0
            threads0, cpu0, t0 = thread_cpu(proc.pid), cpu_seconds(proc.pid), time.monotonic()
            time.sleep(seconds)
            threads1, cpu1, t1 = thread_cpu(proc.pid), cpu_seconds(proc.pid), time.monotonic()
            rss, load1 = rss_mb(proc.pid), os.getloadavg()[0]
            received = (peers.received if peers else 0) - received0
            proc.send_signal(signal.SIGTERM)
            out, _ = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            if peers is not None:
                peers.close()
            errors.seek(0)
            for line in errors:
                if "|Info " not in line and "|Debug" not in line:
                    print(f"stage {stage} child: {line.rstrip()}", file=sys.stderr)
    window = t1 - t0
    groups: dict[str, float] = {}
    names: Counter[str] = Counter()
    for tid, (name, cpu) in threads1.items():
        # By who started it (the ready line); a thread started later, by its name.
        group = "main" if tid == proc.pid else next(
            (g for g in ("mavsdk", "zenoh") if tid in started.get(g, ())),
            "other" if name == "python" else "zenoh")
        cpu -= threads0.get(tid, (name, 0.0))[1]
        groups[group] = groups.get(group, 0.0) + cpu
        names[f"{group}/{name}"] += 1
        groups[f"{group}/{name}"] = groups.get(f"{group}/{name}", 0.0) + cpu
    child_rates: dict[str, float] = {}
    for line in out.splitlines():  # the counts, and whatever else MAVSDK wrote there
        if line.startswith("{"):
            child_rates = json.loads(line)
        elif line.strip():
            print(f"stage {stage} child (stdout): {line}", file=sys.stderr)
    return StageResult(
        stage=stage, cpu=100 * (cpu1 - cpu0) / window,
        groups={g: 100 * c / window for g, c in groups.items() if "/" not in g},
        names={f"{g} x{n}": 100 * groups[g] / window for g, n in names.items()},
        rss=rss, load=(load0, load1), rates=child_rates, peers_in=received / window)


def report(rows: list[StageResult], seconds: float) -> None:
    print(f"\nCPU % of one core over {seconds:g} s per stage (user + system, /proc), RSS MB,"
          " 1-min load before->after; the child's counts per second")
    print(f"{'stage':<5} {'adds':<32} {'total':>6} {'main':>6} {'mavsdk':>6} {'zenoh':>6}"
          f" {'other':>6}"
          f" {'RSS':>6}  {'load':<10} counts/s")
    for r in rows:
        g, rates = r.groups, r.rates
        counts = " ".join(f"{k} {v:.1f}" for k, v in sorted(rates.items()))
        if r.stage >= 3:
            counts += f" peers_in {r.peers_in:.1f}"
        print(f"{r.stage:<5} {ADDS[r.stage]:<32} {r.cpu:6.2f} {g.get('main', 0):6.2f}"
              f" {g.get('mavsdk', 0):6.2f} {g.get('zenoh', 0):6.2f} {g.get('other', 0):6.2f}"
              f" {r.rss:6.1f}"
              f"  {r.load[0]:4.1f}->{r.load[1]:<4.1f} {counts}")
    print("\nby thread name (name x threads: % of one core)")
    for r in rows:
        names = ", ".join(f"{k} {v:.2f}" for k, v in sorted(r.names.items(),
                                                              key=lambda kv: -kv[1]))
        print(f"  stage {r.stage}: {names}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--seconds", type=float, default=30.0, help="measured window, s")
    parser.add_argument("--warmup", type=float, default=5.0, help="s after ready, unmeasured")
    parser.add_argument("--stages", default="0,1,2,3")
    parser.add_argument("--zenoh-direct", action="store_true",
                        help="stage 3's pose callback on Zenoh's thread (indirect=False)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--stage", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--mav", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--zen", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--rates", default="", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        rates = [(s, float(r)) for s, r in (p.split("=") for p in args.rates.split(",") if p)]
        asyncio.run(child(args.stage, args.mav, args.zen, rates, args.zenoh_direct))
        return 0
    rows = []
    for stage in (int(s) for s in args.stages.split(",")):
        rows.append(run_stage(stage, args.seconds, args.warmup, args.zenoh_direct))
        r = rows[-1]
        print(f"stage {stage}: {r.cpu:.2f} % (load {r.load[0]:.1f})", flush=True)
    report(rows, args.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
