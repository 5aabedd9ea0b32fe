"""Cost of the signed envelope: seal and open per message, and an agent's share of a core.

Seals and opens real payloads (a pose, a status, a command, a 4 KB mission) with the
node keys of a fresh key directory, `--repeat` times each, and reports the median and p99
per message. From those: the CPU an agent spends on signatures at `--peers` neighbours
putting poses at `--rate` Hz (it opens every one of them) plus its own poses and 2 Hz
status (it seals those). Pure CPU, one thread: nothing is asserted (speed is a
measurement, not a test).

    .venv/bin/python bench/bench_security.py [--repeat 5000] [--peers 24] [--rate 10]
"""

from __future__ import annotations

import argparse
import datetime as dt
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from visswarm_fly.fadar.messages import (
    Command,
    Pose,
    Status,
    encode_command,
    encode_pose,
    encode_status,
    mission_text_hash,
)
from visswarm_fly.orders import MissionHandOut, Target
from visswarm_fly.security import envelope
from visswarm_fly.security.envelope import Sealer
from visswarm_fly.security.keydir import init_keydir, load_private_key
from visswarm_fly.security.keyring import load_keyring
from visswarm_fly.security.replay import ReplayWindow


def timed(action: Callable[[int], object], repeat: int) -> tuple[float, float]:
    """(median, p99) seconds of `action(i)` over `repeat` calls."""
    samples = []
    for i in range(repeat):
        start = time.perf_counter()
        action(i)
        samples.append(time.perf_counter() - start)
    samples.sort()
    return statistics.median(samples), samples[int(0.99 * (len(samples) - 1))]


def payloads(now: float) -> dict[str, tuple[str, bytes]]:
    """name -> (signer, payload) of one message of each kind."""
    yaml = "# mission\n" + "x: 1.0\n" * 585  # ~4 KB
    pose = Pose(3, 1234, now, 47.397742, 8.545594, 488.1, (1.2, -0.4, 0.05))
    status = Status(3, 99, now, "swarm", "OFFBOARD", True, True, True, (10.0, 5.0, 8.0),
                    (1.0, 2.0, 8.0), (0.1, 0.2, 0.0), {k: 0.05 for k in range(1, 25)},
                    0.0333, 0.001, {"stale": 3})
    command = Command(17, now, "ground", "all", Target((10.0, 5.0, 8.0)))
    mission = Command(18, now, "ground", "all", MissionHandOut(yaml, mission_text_hash(yaml)))
    return {
        "pose": ("agent-3", encode_pose(pose)),
        "status": ("agent-3", encode_status(status)),
        "command": ("ground", encode_command(command)),
        "mission": ("ground", encode_command(mission)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5000)
    parser.add_argument("--peers", type=int, default=24)
    parser.add_argument("--rate", type=float, default=10.0, help="pose rate, Hz")
    args = parser.parse_args()
    now = dt.datetime.now(dt.UTC)
    with tempfile.TemporaryDirectory() as tmp:
        keydir = init_keydir(Path(tmp) / "keys", [3], ["127.0.0.1"], now, 30)
        keyring = load_keyring(keydir, now)
        sealers = {n: Sealer(n, load_private_key(keydir.key(n))) for n in ("ground", "agent-3")}
    t = now.timestamp()
    costs: dict[str, tuple[float, float]] = {}
    print(f"{'message':8} {'bytes':>6} {'seal p50':>9} {'p99':>8} {'open p50':>9} {'p99':>8}  (µs)")
    for name, (signer, payload) in payloads(t).items():
        sealer = sealers[signer]
        topic = f"visswarm/visswarm/{name}"
        sealed = [sealer.seal(payload, t, topic) for _ in range(args.repeat)]
        seal_cost = timed(lambda _i: sealer.seal(payload, t, topic), args.repeat)  # noqa: B023
        window = ReplayWindow()
        open_cost = timed(
            lambda i: envelope.open(sealed[i], keyring, signer, t, window, topic),  # noqa: B023
            args.repeat,
        )
        costs[name] = (seal_cost[0], open_cost[0])
        print(f"{name:8} {len(payload):6d} {seal_cost[0] * 1e6:9.1f} {seal_cost[1] * 1e6:8.1f}"
              f" {open_cost[0] * 1e6:9.1f} {open_cost[1] * 1e6:8.1f}")
    opened = args.peers * args.rate
    sealed_per_s = args.rate + 2.0  # own poses + 2 Hz status
    per_second = opened * costs["pose"][1] + sealed_per_s * costs["pose"][0]
    print(
        f"agent at {args.peers} peers x {args.rate:g} Hz: opens {opened:g} poses/s, seals"
        f" {sealed_per_s:g} messages/s -> {per_second * 100:.2f} % of a core"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
