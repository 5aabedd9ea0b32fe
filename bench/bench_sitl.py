"""SITL stub throughput: N vehicles in one process, each listened to by pymavlink.

Starts `python -m visswarm_fly.sitl --count N` (one process, one scheduler), then counts
per vehicle the LOCAL_POSITION_NED (target 30 Hz), GLOBAL_POSITION_INT and ATTITUDE
(50 Hz) messages that arrive over ~10 s, and the stub's CPU use, while it also receives
30 Hz acceleration setpoints per vehicle as the onboard agents send. Prints the figures;
nothing is asserted (speed is a measurement, not a test).

    .venv/bin/python bench/bench_sitl.py [--count 20] [--seconds 10]
"""

from __future__ import annotations

import argparse
import math
import os
import random
import selectors
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")  # the stub speaks MAVLink 2
from pymavlink.dialects.v20 import common as mavlink

WATCHED = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE", "HEARTBEAT")
TARGET_HZ = {"LOCAL_POSITION_NED": 30.0, "GLOBAL_POSITION_INT": 50.0, "ATTITUDE": 50.0,
             "HEARTBEAT": 1.0}


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process, s (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--setpoint-hz", type=float, default=30.0,
                        help="acceleration setpoints sent to every vehicle (0: none)")
    args = parser.parse_args()
    base = random.randrange(21000, 28000)
    selector = selectors.DefaultSelector()
    socks = []
    for i in range(args.count):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        sock.bind(("127.0.0.1", base + i))
        sock.setblocking(False)
        parser_i = mavlink.MAVLink(None)
        parser_i.robust_parsing = True
        selector.register(sock, selectors.EVENT_READ, (i, parser_i))
        socks.append(sock)
    stub = subprocess.Popen([sys.executable, "-m", "visswarm_fly.sitl", "--count",
                             str(args.count), "--base-port", str(base)],
                            stderr=subprocess.DEVNULL)
    counts = [dict.fromkeys(WATCHED, 0) for _ in range(args.count)]
    sender = mavlink.MAVLink(None, srcSystem=250, srcComponent=191)
    next_setpoint = time.monotonic()
    sent = 0
    last_lpn = [0.0] * args.count
    gaps: list[float] = []
    try:
        # 2 s of warm-up from the first message (the stub's start-up, numba's import and
        # its kernel load, takes 1-3 s on a busy machine), given up after 30 s of silence.
        launched = time.monotonic()
        warm_until = math.inf
        start = end = 0.0
        cpu_start = 0.0
        measuring = False
        while True:
            now = time.monotonic()
            if warm_until == math.inf and now - launched > 30.0:
                raise SystemExit("the stub sent nothing for 30 s")
            if not measuring and now >= warm_until:
                measuring, start, cpu_start = True, now, cpu_seconds(stub.pid)
                end = start + args.seconds
                counts = [dict.fromkeys(WATCHED, 0) for _ in range(args.count)]
            if measuring and now >= end:
                break
            if args.setpoint_hz > 0 and now >= next_setpoint:
                next_setpoint += 1.0 / args.setpoint_hz
                for i, sock in enumerate(socks):
                    packet = sender.set_position_target_local_ned_encode(
                        0, i + 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b0000_1100_0011_1111,
                        0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0, 0).pack(sender)
                    sock.sendto(packet, ("127.0.0.1", base + 40 + i))
                    sent += measuring
            for key, _ in selector.select(timeout=0.005):
                index, parser_i = key.data
                while True:
                    try:
                        data = key.fileobj.recv(65535)  # type: ignore[union-attr]
                    except BlockingIOError:
                        break
                    for msg in parser_i.parse_buffer(data) or []:
                        if warm_until == math.inf:
                            warm_until = time.monotonic() + 2.0
                        kind = msg.get_type()
                        if kind in counts[index]:
                            counts[index][kind] += 1
                        if kind == "LOCAL_POSITION_NED" and measuring:
                            arrival = time.monotonic()
                            if last_lpn[index] > 0.0:
                                gaps.append(arrival - last_lpn[index])
                            last_lpn[index] = arrival
        elapsed = time.monotonic() - start
        cpu = cpu_seconds(stub.pid) - cpu_start
    finally:
        stub.send_signal(signal.SIGINT)
        stub.wait(timeout=10)
        for sock in socks:
            sock.close()

    print(f"SITL stub: {args.count} vehicles in one process, {elapsed:.1f} s measured, "
          f"{os.cpu_count()} CPUs")
    print(f"stub CPU: {cpu / elapsed * 100:.0f}% of one core; {sent / elapsed / args.count:.1f} "
          "setpoints/s sent to each vehicle")
    for kind in WATCHED:
        rates = [c[kind] / elapsed for c in counts]
        target = TARGET_HZ[kind]
        within = sum(abs(r - target) <= 0.05 * target for r in rates)
        print(f"{kind:20s} target {target:5.1f} Hz: min {min(rates):6.2f}  mean "
              f"{sum(rates) / len(rates):6.2f}  max {max(rates):6.2f} Hz; "
              f"{within}/{len(rates)} vehicles within 5% (ratio min/target "
              f"{min(rates) / target:.3f})")
    gaps.sort()
    print(f"LOCAL_POSITION_NED gaps: median {gaps[len(gaps) // 2] * 1e3:.1f} ms, p99 "
          f"{gaps[int(len(gaps) * 0.99)] * 1e3:.1f} ms, max {gaps[-1] * 1e3:.1f} ms "
          "(sent on a 100 Hz tick: 30 Hz alternates 30/40 ms gaps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
