"""Onboard agents at scale: N agent processes + N SITL stub vehicles on this machine.

    .venv/bin/python bench/bench_agent.py [--agents 10] [--fly 20] [--secure] [--pose-rate 10]

Takes every agent off, switches the swarm on, gives everyone a shared target (so the
swarm moves), flies `--fly` seconds, lands, stops the agents and reads each agent's
run-log summary. Prints per agent and overall: control-loop period and jitter
(|period - 1/30 s|) p50/p99, missed deadlines (an iteration starting more than half a
period late), age of the neighbour poses when the controller used them (p50/p99), and the
CPU each agent process used while swarming (% of one core). Targets: missed
deadlines < 1 %, neighbour age p99 < 150 ms. Also each agent's Zenoh bandwidth while
swarming (bytes/s out and in, from the kernel's per-socket counters, `ss`), and what a
30 Hz tick would draw against the SITL's truth (bench/pose_probe.py: pose age, position
error with and without latency compensation, p50/p99).
`--secure`: every node with keys made for the run (TLS, access control, signed
messages); default `--insecure` agents.
`--pose-rate HZ`: the mission's `observation.fadar.rate` (poses per second, 10 default).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import TypedDict

import numpy as np
import yaml
from pose_probe import PoseProbe  # bench/ itself: the script's directory

from visswarm_fly.fadar import keys
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.message_decoding import decode_status
from visswarm_fly.fadar.messages import Command, MessageError, Status, encode_command
from visswarm_fly.fadar.session import ZenohSettings, open_session
from visswarm_fly.fadar.session_port import ReceivedSample
from visswarm_fly.launch.ports import free_port_block
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.orders import Heartbeat, Land, Order, Swarm, Takeoff, Target
from visswarm_fly.security.signed_codec import SignedCodec
from visswarm_fly.sitl import Fleet

SWARM = "bench"
# Below Linux's ephemeral ports (32768-60999), where an outgoing connection could take a
# port between the check and the bind; the agent tests' range (a bench never runs beside them).
PORTS = (29000, 32699)
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def free_block(size: int) -> int:
    return free_port_block(size, *PORTS)


def tcp_bytes(pids: list[int]) -> dict[int, tuple[int, int]]:
    """(sent, received) TCP payload bytes so far over every open socket of each process
    (Linux `ss -tinp`: the kernel's per-socket counters; Zenoh's framing included, TCP/IP
    headers not). Sockets closed in between are missed, so sample while the mesh is up."""
    out = subprocess.run(["ss", "-tinpH"], capture_output=True, text=True).stdout
    totals = {pid: [0, 0] for pid in pids}
    owner: int | None = None
    for line in out.splitlines():
        if "users:((" in line:
            owner = next((p for p in pids if f"pid={p}," in line), None)
        elif owner is not None:
            for field in line.split():
                if field.startswith("bytes_sent:"):
                    totals[owner][0] += int(field.split(":")[1])
                elif field.startswith("bytes_received:"):
                    totals[owner][1] += int(field.split(":")[1])
            owner = None
    return {pid: (sent, received) for pid, (sent, received) in totals.items()}


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS  # utime + stime


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


class Ground:
    """Commands out, statuses in, heartbeat at 2 Hz."""

    def __init__(self, zen: int, n: int, keys_dir: Path | None = None) -> None:
        settings = ZenohSettings(
            listen=(f"tcp/127.0.0.1:{zen}",),
            connect=tuple(f"tcp/127.0.0.1:{zen + k}" for k in range(1, n + 1)),
        )
        self.codec: Codec = PLAIN
        if keys_dir is not None:
            from visswarm_fly.security.node import load_node

            node = load_node(keys_dir, "ground", SWARM)
            settings, self.codec = node.zenoh_settings(settings), SignedCodec(node)
        self.session = open_session(settings)
        self.statuses: dict[int, Status] = {}
        self.first_idle: dict[int, float] = {}  # monotonic s of each agent's first "idle"
        self.rejected: dict[str, int] = {}  # statuses this side could not open, by reason
        self.lock = threading.Lock()
        self.seq = int(time.time() * 1000)
        self.sub = self.session.declare_subscriber(keys.status_all(SWARM), self._on_status)
        self.stop = threading.Event()
        self.beat = threading.Thread(target=self._beat, daemon=True)
        self.beat.start()

    def _on_status(self, sample: ReceivedSample) -> None:
        with self.lock:
            try:
                opened = self.codec.open(str(sample.key_expr), sample.payload.to_bytes(),
                                         time.time())
                status = decode_status(opened.payload)
            except MessageError as error:
                self.rejected[error.reason] = self.rejected.get(error.reason, 0) + 1
                return
            self.statuses[status.id] = status
            if status.state == "idle":
                self.first_idle.setdefault(status.id, time.monotonic())

    def _beat(self) -> None:
        while not self.stop.wait(0.5):
            self.send(Heartbeat())

    def send(self, order: Order) -> None:
        # Numbered and put under one lock: the heartbeat thread sends too, and a command
        # put after a newer-numbered one would be dropped as out of order.
        with self.lock:
            self.seq += 1
            command = Command(seq=self.seq, stamp=time.time(), sender="bench", target="all",
                              order=order)
            key = keys.cmd_key(SWARM, "all")
            self.session.put(key, self.codec.seal(encode_command(command), command.stamp, key))

    def wait_all(self, n: int, state: str, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                states = [self.statuses[k].state if k in self.statuses else "" for k in
                          range(1, n + 1)]
            if all(s == state for s in states):
                return True
            time.sleep(0.1)
        print(f"  timed out waiting for {state}: {states}", file=sys.stderr)
        return False

    def close(self) -> None:
        self.stop.set()
        self.beat.join(2.0)
        self.sub.undeclare()
        self.session.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, default=10)
    parser.add_argument("--fly", type=float, default=20.0, help="seconds of swarming measured")
    parser.add_argument("--secure", action="store_true", help="TLS, access control, signatures")
    parser.add_argument("--ready-timeout", type=float, default=120.0,
                        help="s to wait for every agent to start (many agents, loaded machine)")
    parser.add_argument("--pose-rate", type=float, default=10.0,
                        help="observation.fadar.rate: poses per second each agent shares")
    args = parser.parse_args()
    n = args.agents
    work = Path(tempfile.mkdtemp(prefix="bench-agent-"))
    keys_dir = None
    if args.secure:
        import datetime as dt

        from visswarm_fly.security.keydir import DEFAULT_HOSTS, init_keydir

        keys_dir = work / "keys"
        init_keydir(keys_dir, range(1, n + 1), DEFAULT_HOSTS, dt.datetime.now(dt.UTC), 2)

    def security(k: int) -> list[str]:
        """Agent k's own key directory (a node refuses the master copy keys_dir)."""
        if keys_dir is None:
            return ["--insecure"]
        from visswarm_fly.security.node import export_node

        own = export_node(keys_dir, f"agent-{k}", work / "node-keys" / f"agent-{k}")
        return ["--keys", str(own.path)]

    mission = work / "mission.yaml"
    mission.write_text(yaml.safe_dump({
        "name": "bench-agent",
        "swarm": {"agents": n, "start": {"positions": [[6.0 * i, 0.0, 5.0] for i in range(n)]}},
        "controller": {"drag": 0.5, "target": {"kp": 0.3, "ki": 0.0, "kd": 1.2, "max": 1.0}},
        "flight": {"takeoff_altitude": 5.0, "ground_hold_after": 30.0, "ground_land_after": 60.0},
        "observation": {"fadar": {"rate": args.pose_rate}},
    }))
    mav, zen = free_block(40 + n + 1), free_block(n + 2)
    procs: list[subprocess.Popen[bytes]] = []
    with Fleet(count=n, base_port=mav) as fleet:
        ground = Ground(zen, n, keys_dir)
        launched = time.monotonic()
        try:
            for k in range(1, n + 1):
                cmd = [sys.executable, "-m", "visswarm_fly.cli", "agent", "--id", str(k),
                       "--connect", f"udpin://127.0.0.1:{mav + k - 1}", "--swarm", SWARM,
                       "--mission", str(mission), "--log-dir", str(work),
                       "--zenoh-listen", f"tcp/127.0.0.1:{zen + k}", *security(k)]
                for j in range(n + 1):
                    if j != k:
                        cmd += ["--zenoh-connect", f"tcp/127.0.0.1:{zen + j}"]
                procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL,
                                              stderr=(work / f"agent-{k}.err").open("wb")))
            mode = "secured" if keys_dir is not None else "insecure"
            print(f"{n} agents ({mode}, poses at {args.pose_rate:g} Hz) + {n} SITL vehicles, "
                  f"logs in {work}")
            if not ground.wait_all(n, "idle", args.ready_timeout):
                return 1
            ready = sorted(t - launched for t in ground.first_idle.values())
            print(f"  start to ready (first idle status; all {n} started at once): "
                  f"median {ready[len(ready) // 2]:.2f} s, last {ready[-1]:.2f} s")
            print(f"  agent 1's Zenoh port {zen + 1}: {probe_tls(zen + 1, keys_dir)}")
            ground.send(Takeoff(5.0))
            if not ground.wait_all(n, "hold", 90.0):
                return 1
            ground.send(Swarm(True))
            if not ground.wait_all(n, "swarm", 30.0):
                return 1
            ground.send(Target((27.0, 10.0, 6.0)))
            probe = PoseProbe(ground.session, SWARM, fleet, load_mission(mission).origin)
            probe.start()
            pids = [p.pid for p in procs]
            net0 = tcp_bytes(pids)
            cpu0, t0 = [cpu_seconds(p.pid) for p in procs], time.monotonic()
            load0 = os.getloadavg()[0]
            time.sleep(args.fly)
            cpu1, t1 = [cpu_seconds(p.pid) for p in procs], time.monotonic()
            rss = [rss_mb(p.pid) for p in procs]
            print(f"  RSS per agent while swarming: mean {sum(rss) / n:.0f} MB, "
                  f"max {max(rss):.0f} MB")
            print_bandwidth(net0, tcp_bytes(pids), t1 - t0)
            probe.stop()
            print_probe(probe.figures())
            # The machine may be shared: the figures depend on what else runs.
            print(f"  load average (1 min) {load0:.1f} -> {os.getloadavg()[0]:.1f} "
                  f"on {os.cpu_count()} CPUs while swarming")
            print_drops(ground)
            ground.send(Land())
            ground.wait_all(n, "idle", 60.0)
            print(f"  SITL scheduler overruns: {fleet.overruns}")
        finally:
            for p in procs:
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            for p in procs:
                try:
                    p.wait(10.0)
                except subprocess.TimeoutExpired:
                    p.kill()
            ground.close()
    report(work, n, [(b - a) / (t1 - t0) for a, b in zip(cpu0, cpu1, strict=True)])
    return 0


def print_bandwidth(before: dict[int, tuple[int, int]], after: dict[int, tuple[int, int]],
                    seconds: float) -> None:
    """Each agent's Zenoh traffic while swarming, bytes/s out and in (mean and worst)."""
    rates = [((after[p][0] - before[p][0]) / seconds, (after[p][1] - before[p][1]) / seconds)
             for p in before]
    out, into = [r[0] for r in rates], [r[1] for r in rates]
    print(f"  bandwidth per agent while swarming (TCP payload, Zenoh framing included): out "
          f"mean {np.mean(out):.0f} B/s (max {max(out):.0f}), in mean {np.mean(into):.0f} B/s "
          f"(max {max(into):.0f})")


def print_probe(f: dict[str, float]) -> None:
    """The pose probe's figures (bench/pose_probe.py): what a 30 Hz tick would draw."""
    if not f:
        print("  pose probe: no poses")
        return
    print(f"  pose probe ({f['samples']:.0f} tick x vehicle samples): pose age p50/p99 "
          f"{f['age_p50'] * 1000:.0f}/{f['age_p99'] * 1000:.0f} ms; position error "
          f"compensated p50/p99 {f['comp_err_p50']:.3f}/{f['comp_err_p99']:.3f} m, "
          f"uncompensated {f['raw_err_p50']:.3f}/{f['raw_err_p99']:.3f} m; past the horizon "
          f"{100 * f['dropped']:.2f} %")


def print_drops(ground: Ground) -> None:
    """Messages dropped so far, by reason: each agent's own counters (its last status) and
    the statuses the bench could not open. All 0 when every node seals and opens alike."""
    with ground.lock:
        dropped = {k: dict(s.dropped) for k, s in sorted(ground.statuses.items())}
        rejected = dict(ground.rejected)
    total: dict[str, int] = {}
    for counts in dropped.values():
        for reason, count in counts.items():
            total[reason] = total.get(reason, 0) + count
    nonzero = {k: v for k, v in dropped.items() if any(v.values())}
    print(f"  dropped by the agents, all reasons: {sum(total.values())} {total or ''}"
          f"{' per agent ' + str(nonzero) if nonzero else ''}; statuses the bench could not "
          f"open: {sum(rejected.values())} {rejected or ''}")


def probe_tls(port: int, keys_dir: Path | None) -> str:
    """What agent 1's Zenoh listen port answers to a TLS handshake (as the ground, with
    the run's keys): the protocol and the agent's certificate, or why it failed."""
    import socket
    import ssl

    context = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    context.check_hostname = False
    if keys_dir is None:
        context.verify_mode = ssl.CERT_NONE
    else:
        context.load_verify_locations(keys_dir / "ca.pem")
        context.load_cert_chain(keys_dir / "ground.pem", keys_dir / "ground.key")
    try:
        with (
            socket.create_connection(("127.0.0.1", port), 5.0) as raw,
            context.wrap_socket(raw) as tls,
        ):
            cert = tls.getpeercert() or {}
            verified = ", verified by the swarm CA" if keys_dir is not None else ""
            return f"{tls.version()}, certificate subject {cert.get('subject', '?')}{verified}"
    except (OSError, ssl.SSLError) as error:
        return f"no TLS ({type(error).__name__}: {error})"


class AgentRunSummary(TypedDict, total=False):
    """The `summary` event of an agent's run log (JSONL; `agent.publishing.run_summary`),
    the fields the benches read: loop period and jitter percentiles (s), deadlines missed
    of the loop's iterations, neighbour pose ages (s, from the sender's stamp; `receive_`:
    from arrival)."""

    event: str
    iterations: int
    missed: int
    period_p50: float
    period_p99: float
    jitter_p50: float
    jitter_p99: float
    age_p50: float
    age_p99: float
    receive_age_p99: float


def report(work: Path, n: int, cpu: list[float]) -> None:
    rows: list[AgentRunSummary] = []
    for k in range(1, n + 1):
        summary: AgentRunSummary = {}
        for path in work.glob(f"agent-{k}-*.jsonl"):
            for line in path.read_text().splitlines():
                event = json.loads(line)
                if event.get("event") == "summary":
                    summary = event
        rows.append(summary)
    ms = 1000.0
    print(f"{'id':>3} {'period p50/p99 ms':>18} {'jitter p50/p99 ms':>18} {'missed':>8} "
          f"{'age p50/p99(rx) ms':>18} {'cpu %':>6}")
    for k, (row, c) in enumerate(zip(rows, cpu, strict=True), start=1):
        if "period_p50" not in row:
            print(f"{k:>3} no summary")
            continue
        missed = 100.0 * row["missed"] / max(1, row["iterations"])
        nan = float("nan")
        a50, a99, r99 = (row.get("age_p50", nan) * ms, row.get("age_p99", nan) * ms,
                         row.get("receive_age_p99", nan) * ms)
        print(f"{k:>3} {row['period_p50'] * ms:8.1f}/{row['period_p99'] * ms:<8.1f} "
              f"{row['jitter_p50'] * ms:8.2f}/{row['jitter_p99'] * ms:<8.2f} {missed:7.2f}% "
              f"{a50:6.0f}/{a99:<4.0f}({r99:3.0f})"
              f" {100 * c:6.1f}")
    good = [r for r in rows if "period_p50" in r]
    if not good:
        return
    iterations = sum(r["iterations"] for r in good)
    missed = sum(r["missed"] for r in good)
    ages99 = [r["age_p99"] for r in good if "age_p99" in r]
    rx99 = [r["receive_age_p99"] for r in good if "receive_age_p99" in r]
    print(f"overall: period p50 {np.median([r['period_p50'] for r in good]) * ms:.1f} ms, "
          f"worst p99 {max(r['period_p99'] for r in good) * ms:.1f} ms; jitter p99 worst "
          f"{max(r['jitter_p99'] for r in good) * ms:.2f} ms; missed deadlines "
          f"{100.0 * missed / iterations:.2f} % of {iterations} (target < 1 %); neighbour age "
          f"p99 worst {max(ages99) * ms if ages99 else float('nan'):.0f} ms from the sender's "
          f"stamp (mean of the agents' p99 {np.mean(ages99) * ms if ages99 else float('nan'):.0f} "
          f"ms), {max(rx99) * ms if rx99 else float('nan'):.0f} ms from arrival "
          f"(target < 150 ms); "
          f"CPU per agent mean {100 * float(np.mean(cpu)):.1f} % of a core")


if __name__ == "__main__":
    sys.exit(main())
