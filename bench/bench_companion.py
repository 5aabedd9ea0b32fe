"""A companion computer's budget: agents confined to a CPU quota fly a swarm with the others.

    .venv/bin/python bench/bench_companion.py [--agents 5] [--confine 1] [--quota 0.25]
        [--fly 30] [--tree K=PATH ...] [--kernels K=MODE ...]

Starts N agent processes and N SITL stub vehicles (as `bench_agent.py`: take-off, swarm, a
shared target, `--fly` s of swarming, land). Each agent named in `--confine` (ids, or
"all") runs from its first instruction in a cgroup of its own whose CPU quota is
`--quota` of one core (cgroup v2 `cpu.max` "25000 100000" at 0.25; on a cgroup-v1 machine
the cpu controller's `cpu.cfs_quota_us` / `cpu.cfs_period_us`, the same scheduler
mechanism): a companion computer's core, 2-4x slower than a desktop's, as a quarter of
one. Needs root (or a delegated cgroup) to create the groups.

Per agent it prints: CPU s from start to `ready` (the first `idle` status), CPU while
swarming (% of one core, user + system), RSS, missed control ticks (% of iterations, an
iteration starting more than half a period late) and neighbour pose age p99 (from the
sender's stamp) from its run-log summary, and for a confined one how often the quota
throttled it (periods throttled / periods, s held back). Then the CPU by thread and the
RSS by mapping of the first confined agent (bench/agent_profile.py). The check before
flying: every confined agent misses < 1 % of its ticks with pose age p99 < 150 ms.

`--tree K=PATH` runs agent K from another source tree (PYTHONPATH=PATH): the code before
a change flies beside the code after it in one run, e.g. `--confine 1,2 --tree
2=/tmp/old` (PATH holds a `visswarm_fly` package). `--kernels K=MODE` runs agent K with
`VISSWARM_FLY_KERNELS=MODE` (`jit`: under numba, the pair of the agent without numba that
every other agent is by default: visswarm_fly/jit).
The machine's load average is printed beside the figures: CPU times stay comparable on a
busy machine, tick misses and ages do not (a quota is a ceiling; load takes more).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # for tests.ports

from agent_profile import cpu_by_thread_name, rss_by_mapping, thread_cpu
from bench_agent import SWARM, AgentRunSummary, Ground, cpu_seconds, free_block, rss_mb

from visswarm_fly.orders import Land, Swarm, Takeoff, Target
from visswarm_fly.sitl import Fleet

PERIOD_US = 100_000


def _mounts() -> list[tuple[str, str, list[str]]]:
    rows = []
    for line in Path("/proc/mounts").read_text().splitlines():
        _dev, mount, fstype, options = line.split()[:4]
        rows.append((mount, fstype, options.split(",")))
    return rows


@dataclass
class Quota:
    """One cgroup with a CPU quota (`fraction` of one core), v2 where the cpu controller is
    there, else v1's cpu controller. `path` is the group's directory."""

    name: str
    fraction: float
    version: str = ""
    path: Path = field(default_factory=Path)

    def create(self) -> Quota:
        quota_us = round(self.fraction * PERIOD_US)
        mounts = _mounts()
        for mount, fstype, _options in mounts:
            controllers = Path(mount) / "cgroup.controllers"
            if (
                fstype == "cgroup2"
                and controllers.exists()
                and ("cpu" in controllers.read_text().split())
            ):
                root = Path(mount)
                subtree = root / "cgroup.subtree_control"
                if "cpu" not in subtree.read_text().split():
                    subtree.write_text("+cpu")
                self.version, self.path = "v2", root / self.name
                self.path.mkdir(exist_ok=True)
                (self.path / "cpu.max").write_text(f"{quota_us} {PERIOD_US}")
                return self
        for mount, fstype, options in mounts:
            if fstype == "cgroup" and "cpu" in options:
                self.version, self.path = "v1", Path(mount) / self.name
                self.path.mkdir(exist_ok=True)
                (self.path / "cpu.cfs_period_us").write_text(str(PERIOD_US))
                (self.path / "cpu.cfs_quota_us").write_text(str(quota_us))
                return self
        raise SystemExit("no cgroup hierarchy with the cpu controller (cgroup2 cpu.max or v1 cpu)")

    def describe(self) -> str:
        if self.version == "v2":
            return f"cgroup v2 {self.path}: cpu.max {(self.path / 'cpu.max').read_text().strip()}"
        quota = (self.path / "cpu.cfs_quota_us").read_text().strip()
        period = (self.path / "cpu.cfs_period_us").read_text().strip()
        return f"cgroup v1 {self.path}: cpu.cfs_quota_us {quota} / cpu.cfs_period_us {period}"

    def enter(self) -> None:
        """Put the calling process in the group (a child's preexec_fn: before exec)."""
        (self.path / "cgroup.procs").write_text(str(os.getpid()))

    def throttling(self) -> tuple[int, int, float]:
        """(periods, periods throttled, s held back) so far."""
        stat = dict(line.split() for line in (self.path / "cpu.stat").read_text().splitlines())
        held = int(stat["throttled_usec"]) / 1e6 if "throttled_usec" in stat else (
            int(stat.get("throttled_time", 0)) / 1e9)
        return int(stat.get("nr_periods", 0)), int(stat.get("nr_throttled", 0)), held

    def remove(self) -> None:
        for _ in range(50):
            try:
                self.path.rmdir()
                return
            except OSError:
                time.sleep(0.1)


def parse_ids(text: str, n: int) -> list[int]:
    if text == "all":
        return list(range(1, n + 1))
    return [int(x) for x in text.split(",") if x]


def summary_of(work: Path, k: int) -> AgentRunSummary:
    for path in work.glob(f"agent-{k}-*.jsonl"):
        for line in path.read_text().splitlines():
            event = json.loads(line)
            if event.get("event") == "summary":
                summary: AgentRunSummary = event
                return summary
    return {}


def wait_state(ground: Ground, n: int, state: str, timeout: float,
               pids: dict[int, int] | None = None,
               ready_cpu: dict[int, float] | None = None) -> bool:
    """Wait until every agent reports `state`; with `pids`, note each agent's CPU s at its
    first idle status (start to `ready`) in `ready_cpu`."""
    end = time.monotonic() + timeout
    states: list[str] = []
    while time.monotonic() < end:
        with ground.lock:
            states = [ground.statuses[k].state if k in ground.statuses else "" for k in
                      range(1, n + 1)]
            idle = set(ground.first_idle)
        if pids is not None and ready_cpu is not None:
            for k in idle - set(ready_cpu):
                ready_cpu[k] = cpu_seconds(pids[k])
        if all(s == state for s in states):
            return True
        time.sleep(0.05)
    print(f"  timed out waiting for {state}: {states}", file=sys.stderr)
    return False


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=5)
    parser.add_argument("--confine", default="1", help='agent ids, comma-separated, or "all"')
    parser.add_argument("--quota", type=float, default=0.25, help="fraction of one core")
    parser.add_argument("--fly", type=float, default=30.0, help="seconds of swarming measured")
    parser.add_argument(
        "--tree",
        action="append",
        default=[],
        metavar="K=PATH",
        help="run agent K from the source tree PATH (before/after pairs)",
    )
    parser.add_argument(
        "--kernels",
        action="append",
        default=[],
        metavar="K=MODE",
        help="run agent K with VISSWARM_FLY_KERNELS=MODE (jit, ahead, auto: the default)",
    )
    parser.add_argument("--ready-timeout", type=float, default=180.0)
    args = parser.parse_args()
    n = args.agents
    confined = parse_ids(args.confine, n)
    trees = {int(k): Path(p).resolve() for k, p in (t.split("=", 1) for t in args.tree)}
    kernels = {int(k): mode for k, mode in (t.split("=", 1) for t in args.kernels)}
    work = Path(tempfile.mkdtemp(prefix="bench-companion-"))
    mission = work / "mission.yaml"
    mission.write_text(yaml.safe_dump({
        "name": "bench-companion",
        "swarm": {"agents": n, "start": {"positions": [[6.0 * i, 0.0, 5.0] for i in range(n)]}},
        "controller": {"drag": 0.5, "target": {"kp": 0.3, "ki": 0.0, "kd": 1.2, "max": 1.0}},
        "flight": {"takeoff_altitude": 5.0, "ground_hold_after": 30.0, "ground_land_after": 60.0},
    }))
    quotas = {k: Quota(f"visswarm-companion-{os.getpid()}-{k}", args.quota).create()
              for k in confined}
    mav, zen = free_block(40 + n + 1), free_block(n + 2)
    procs: dict[int, subprocess.Popen[bytes]] = {}
    ready_cpu: dict[int, float] = {}
    figures: dict[int, dict[str, float]] = {}
    try:
        with Fleet(count=n, base_port=mav) as fleet:
            ground = Ground(zen, n)
            try:
                for k in range(1, n + 1):
                    cmd = [sys.executable, "-m", "visswarm_fly.cli", "agent", "--id", str(k),
                           "--connect", f"udpin://127.0.0.1:{mav + k - 1}", "--swarm", SWARM,
                           "--mission", str(mission), "--log-dir", str(work), "--insecure",
                           "--zenoh-listen", f"tcp/127.0.0.1:{zen + k}"]
                    cmd += [a for j in range(n + 1) if j != k
                            for a in ("--zenoh-connect", f"tcp/127.0.0.1:{zen + j}")]
                    env = dict(os.environ)
                    if k in trees:
                        env["PYTHONPATH"] = str(trees[k])
                    if k in kernels:
                        env["VISSWARM_FLY_KERNELS"] = kernels[k]
                    procs[k] = subprocess.Popen(
                        cmd, stdout=subprocess.DEVNULL, env=env,
                        cwd=trees.get(k), stderr=(work / f"agent-{k}.err").open("wb"),
                        preexec_fn=quotas[k].enter if k in quotas else None,
                    )
                print(f"{n} agents + {n} SITL vehicles, logs in {work}")
                for k, q in quotas.items():
                    print(f"  agent {k} confined: {q.describe()}")
                for k, tree in trees.items():
                    print(f"  agent {k} runs the tree {tree}")
                pids = {k: p.pid for k, p in procs.items()}
                if not wait_state(ground, n, "idle", args.ready_timeout, pids, ready_cpu):
                    return 1
                ground.send(Takeoff(5.0))
                if not wait_state(ground, n, "hold", 120.0):
                    return 1
                ground.send(Swarm(True))
                if not wait_state(ground, n, "swarm", 60.0):
                    return 1
                ground.send(Target((27.0, 10.0, 6.0)))
                time.sleep(2.0)  # settle into swarming
                load0 = os.getloadavg()[0]
                throttle0 = {k: q.throttling() for k, q in quotas.items()}
                first = confined[0] if confined else 1
                threads0 = thread_cpu(pids[first])
                cpu0, t0 = {k: cpu_seconds(p) for k, p in pids.items()}, time.monotonic()
                time.sleep(args.fly)
                cpu1, t1 = {k: cpu_seconds(p) for k, p in pids.items()}, time.monotonic()
                threads1 = thread_cpu(pids[first])
                throttle1 = {k: q.throttling() for k, q in quotas.items()}
                load1 = os.getloadavg()[0]
                for k, pid in pids.items():
                    figures[k] = {"cpu": (cpu1[k] - cpu0[k]) / (t1 - t0), "rss": rss_mb(pid)}
                    if k in quotas:
                        a, b = throttle0[k], throttle1[k]
                        figures[k].update(periods=b[0] - a[0], throttled=b[1] - a[1],
                                          held=b[2] - a[2])
                smaps = rss_by_mapping(pids[first])
                ground.send(Land())
                wait_state(ground, n, "idle", 90.0)
                print(f"  SITL scheduler overruns: {fleet.overruns}")
            finally:
                for p in procs.values():
                    if p.poll() is None:
                        p.send_signal(signal.SIGTERM)
                for p in procs.values():
                    try:
                        p.wait(15.0)
                    except subprocess.TimeoutExpired:
                        p.kill()
                ground.close()
    finally:
        for q in quotas.values():
            q.remove()
    print(
        f"load average (1 min) {load0:.1f} -> {load1:.1f} on {os.cpu_count()} CPUs while "
        f"swarming {t1 - t0:.0f} s"
    )
    report(work, n, quotas, trees, kernels, ready_cpu, figures)
    print_profile(first, pids[first], threads0, threads1, t1 - t0, smaps)
    return 0


def report(work: Path, n: int, quotas: dict[int, Quota], trees: dict[int, Path],
           kernels: dict[int, str], ready_cpu: dict[int, float],
           figures: dict[int, dict[str, float]]) -> None:
    print(f"{'id':>3} {'quota':>6} {'tree':>6} {'kernels':>7} {'ready CPU s':>11} {'CPU %':>6} "
          f"{'RSS MB':>7} "
          f"{'missed':>8} {'age p99 ms':>10} {'throttled':>16}")
    for k in range(1, n + 1):
        row, f = summary_of(work, k), figures.get(k, {})
        missed = 100.0 * row.get("missed", 0) / max(1, row.get("iterations", 0))
        age = 1000.0 * row.get("age_p99", float("nan"))
        quota = f"{100 * quotas[k].fraction:.0f} %" if k in quotas else "-"
        throttled = (f"{f['throttled']:.0f}/{f['periods']:.0f} {f['held']:.1f} s"
                     if "periods" in f else "-")
        tree = "other" if k in trees else "this"
        mode = kernels.get(k, os.environ.get("VISSWARM_FLY_KERNELS", "auto"))
        print(f"{k:>3} {quota:>6} {tree:>6} {mode:>7} {ready_cpu.get(k, float('nan')):11.2f} "
              f"{100 * f.get('cpu', float('nan')):6.2f} {f.get('rss', float('nan')):7.0f} "
              f"{missed:7.2f}% {age:10.0f} {throttled:>16}")
        if not row:
            print(f"    no run-log summary (see {work}/agent-{k}.err)")
    for k in quotas:
        row = summary_of(work, k)
        missed = 100.0 * row.get("missed", 0) / max(1, row.get("iterations", 0))
        age = row.get("age_p99", float("inf"))
        verdict = "met" if row and missed < 1.0 and age < 0.150 else "NOT met"
        print(
            f"agent {k} at {100 * quotas[k].fraction:.0f} % of a core: missed {missed:.2f} % "
            f"(< 1 %), pose age p99 {1000 * age:.0f} ms (< 150 ms): {verdict}"
        )


def print_profile(k: int, pid: int, before: dict[int, tuple[str, float]],
                  after: dict[int, tuple[str, float]], seconds: float,
                  smaps: dict[str, float]) -> None:
    """Agent k's CPU by thread name (% of one core while swarming) and RSS by mapping."""
    by_name = sorted(cpu_by_thread_name(pid, before, after).items(), key=lambda x: -x[1][1])
    total = sum(cpu for _, (_, cpu) in by_name)
    print(
        f"agent {k}: CPU by thread while swarming, % of one core "
        f"(total {100 * total / seconds:.2f})"
    )
    for name, (count, cpu) in by_name:
        if cpu > 0:
            print(f"  {name:<20} x{count:<3} {100 * cpu / seconds:6.2f}")
    top = sorted(smaps.items(), key=lambda x: -x[1])
    print(f"agent {k}: RSS by mapping, MB (total {sum(smaps.values()):.0f})")
    for name, mb in top[:12]:
        print(f"  {name:<40} {mb:7.1f}")
    rest = sum(mb for _, mb in top[12:])
    print(f"  {'(the rest)':<40} {rest:7.1f}")


if __name__ == "__main__":
    sys.exit(main())
