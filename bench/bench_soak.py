# Over 400 lines: the fleet, agents, station, fault schedule and report of one soak go together.
"""Soak: 10 agents on the SITL stub fly a long mission with a seeded random fault every ~60 s.

    .venv/bin/python bench/bench_soak.py [--agents 10] [--duration 1200] [--every 60]
                                         [--seed 0] [--out DIR]

Real processes (SITL fleet, agents, the ground station: visswarm_fly/launch) on free
loopback ports. The mission repeats a 120 s cycle: a shared goal 25 m north, send the
last two 40 m aside (before anyone is a follower), the other odd ones lead back, land the
last two where they are, release the other even ids (followers) once the two are landing
(not drawn: no follower follows them to their spot), take the two off again and switch
them back into the swarm; at `--duration` everyone lands. The mission's `sim:` has the stub
fleet's vehicle (0.1 s thrust lag, its ground) and its `observation.fadar` the poses' delay
measured in the soak (simulator-only keys), so `visswarm-fly sim` of it is the flight's
simulator. The soak simulates it first (three seeds) and prints that answer beside the flight's.
Every `--every` s (± 15 s, seeded) one fault of these: SIGKILL an agent (the pilot
lands its vehicle, the agent is restarted), SIGSTOP an agent 3 s (then `mission resume`), drop one
vehicle's MAVLink 2 s, partition one agent's Zenoh links 3 s, delay them 300 ms for 20 s,
a peer with stale stamps, junk on every key. Prints: crashes (tracebacks, unexpected exit
codes), pairs closer than 3 m, vehicles landed and disarmed at the end, the faults by kind
with the reaction seen (the agent's states and reasons over the next 15 s), and agent CPU
(% of one core) and memory (RSS) over time. Also writes `<out>/soak.json`.
An agent in failsafe at swarm-on, or before a fault for a reason no fault explains, or
held by its watchdog after a stalled loop, gets `mission resume` (printed; `taken_back` in
soak.json). `bench/soak_close_pairs.py OUT` says where the close pairs came from.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TypedDict

import yaml

from visswarm_fly.fadar.messages import Status
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.launch.ground_tool import pilot_lands, vehicle_state
from visswarm_fly.launch.junk import RawPeer, junk_payloads
from visswarm_fly.launch.local_flight import SWARM, FlightPlan, LocalFlight, warm_up

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")
HOME_SPACING = 6.0  # m east between the SITL fleet's homes (under the start row)
CYCLE = 120.0  # s of mission time
MAVLINK_RELAYED = 2  # the vehicle whose MAVLink passes the UDP relay
ZENOH_RELAYED = 3  # the agent whose Zenoh links pass the TCP relay
ASIDE = 40.0  # m east of the row's middle: where the last two land and take off


def soak_mission(agents: int, duration: float) -> JsonObject:
    """The long mission (see the module docstring) as mission-file data."""
    mid = HOME_SPACING * (agents - 1) / 2
    last_two: list[JsonValue] = [agents - 1, agents]  # agent ids, as the steps list them
    evens: list[JsonValue] = [k for k in range(1, agents + 1) if k % 2 == 0 and k not in last_two]
    odds: list[JsonValue] = [k for k in range(1, agents + 1) if k % 2 == 1 and k not in last_two]
    # Everyone holds its place from swarm on (the start rule would make them followers).
    here = {"position": "here"}
    steps: list[JsonValue] = [{"at": 0.0, "name": "hold", "target": {"agents": "all", **here}}]
    t = 5.0
    while t + CYCLE <= duration:
        steps += [
            {"at": t, "name": "shared goal north",
             "target": {"agents": "all", "position": [mid, 25.0, 5.0]}},
            # As an operator would: the two fly clear of the swarm before they land, and
            # before anyone is a follower (a follower follows whoever it sees), since a
            # landing or climbing vehicle is not drawn (the autopilot's vertical
            # path keeps it clear only when that path is not in the swarm's space).
            {"at": t + 20.0, "name": "the last two aside",
             "target": {"agents": last_two, "position": [mid + ASIDE, 12.0, 5.0]}},
            {"at": t + 35.0, "name": "odd ids lead back",
             "target": {"agents": odds, "position": [mid, 0.0, 5.0]}},
            {"at": t + 50.0, "name": "land the last two", "land": {"agents": last_two}},
            # Released only once the two are landing (not drawn): a follower released while
            # they still swarm aside may follow them, hover over their spot and be there
            # when they climb straight up again.
            {"at": t + 55.0, "name": "release the even ids", "release": {"agents": evens}},
            {"at": t + 70.0, "name": "take them off again",
             "takeoff": {"agents": last_two, "altitude": 5.0}},
            {"at": t + 85.0, "name": "swarm them on again",
             "swarm": {"agents": last_two, "state": True}},
            {"at": t + 85.0, "name": "they hold there",
             "target": {"agents": last_two, **here}},
        ]
        t += CYCLE
    steps.append({"at": duration, "name": "land everyone", "land": {"agents": "all"}})
    return {
        "name": "soak",
        "swarm": {"agents": agents, "radius": 0.5,
                  "start": {"positions": [[HOME_SPACING * i, 0.0, 5.0] for i in range(agents)]}},
        # S_vis 3, not the demo's 10: with the stub's 0.1 s thrust lag the demo's gain flies
        # this 10-agent mission to a min d_min of 2.3-3.1 m in the simulator (3 seeds), S_vis 3
        # to 4.0-4.5 m (5 seeds each, lag 0.1-0.15 s, poses 0.05-0.15 s late).
        "controller": {"response": "planar", "s_att": 3.0, "s_vis": 3.0, "drag": 0.75,
                       "target": {"kp": 0.2, "ki": 0.0, "kd": 0.9, "max": 1.0}},
        # The soak's agents drew poses 0.048 s (p50) / 0.10 s (p99) after they were sent.
        "observation": {"fadar": {"delay": 0.05, "jitter": 0.03}},
        # the flight's limits, the SITL stub's vehicle (0.1 s thrust lag, ground friction)
        "sim": {"duration": duration, "max_speed": 2.0, "max_accel": 2.0, "lag": 0.1,
                "ground_friction": True},
        "flight": {"takeoff_altitude": 5.0, "max_speed": 2.0, "max_accel": 2.0},
        "steps": steps,
    }


class SimulatedRun(TypedDict):
    """One `visswarm-fly sim` run of the soak's mission: its seed and safety figures."""

    seed: int
    min_dmin: float  # m
    pairs_below_3m: int


def simulated(out: Path, mission: JsonObject, seeds: range) -> list[SimulatedRun]:
    """`visswarm-fly sim` of the soak's mission, one run per seed (two at a time): each
    run's seed, min d_min (m) and pairs below 3 m, from its summary.json."""
    path = out / "soak-sim.yaml"
    path.write_text(yaml.safe_dump(mission), encoding="utf-8")

    def one(seed: int) -> SimulatedRun:
        run = out / f"sim-seed-{seed}"
        subprocess.run([sys.executable, "-m", "visswarm_fly.cli", "sim", str(path), "--seed",
                        str(seed), "--out", str(run), "--force"],
                       capture_output=True, timeout=600, check=True)
        summary = json.loads((run / "summary.json").read_text())
        return {"seed": seed, "min_dmin": summary["min_dmin"],
                "pairs_below_3m": summary["pairs_below_3m"]}

    with ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(one, seeds))


# ---------------------------------------------------------------------------- faults


def reaction(flight: LocalFlight, agent_id: int, since: float, seconds: float = 15.0) -> str:
    """The agent's states (in order, repeats folded) and reasons over `seconds` from `since`."""
    time.sleep(max(0.0, since + seconds - time.monotonic()))
    assert flight.observer is not None
    states: list[str] = []
    errors: list[str] = []
    for seen in flight.observer.since(agent_id, since):
        if not states or states[-1] != seen.status.state:
            states.append(seen.status.state)
        if seen.status.last_error and seen.status.last_error not in errors:
            errors.append(seen.status.last_error)
    return "->".join(states) + (f" ({'; '.join(errors)})" if errors else "")


def _swarming(flight: LocalFlight, rng: random.Random, exclude: set[int]) -> int | None:
    assert flight.observer is not None
    ids = []
    for k in range(1, flight.n + 1):
        seen = flight.observer.latest(k)
        if k not in exclude and seen is not None and seen.status.state == "swarm":
            ids.append(k)
    return rng.choice(ids) if ids else None


def kill_agent(flight: LocalFlight, k: int) -> str:
    t0 = time.monotonic()
    flight.signal(f"agent-{k}", signal.SIGKILL)
    time.sleep(4.0)
    held = vehicle_state(flight.mav, k - 1)
    pilot_lands(flight.mav, k - 1)
    end = time.monotonic() + 60.0
    while not ((s := vehicle_state(flight.mav, k - 1, 2.0)) and s.landed and not s.armed):
        if time.monotonic() > end:
            return f"held {held}; NOT down 60 s after the pilot's land"
        time.sleep(0.5)
    flight.start_agent(k)
    back = reaction(flight, k, time.monotonic(), 20.0)
    alt = f"{held.altitude:.1f} m" if held else "?"
    return f"autopilot held at {alt}; pilot landed it in {time.monotonic() - t0:.0f} s; " \
           f"restarted agent: {back}"


def freeze_agent(flight: LocalFlight, k: int) -> str:
    flight.signal(f"agent-{k}", signal.SIGSTOP)
    time.sleep(3.0)
    flight.signal(f"agent-{k}", signal.SIGCONT)
    t0 = time.monotonic()
    seen = reaction(flight, k, t0, 8.0)
    answer = flight.one_shot("resume", str(k))
    return f"{seen}; resume: {answer.stdout.strip() or answer.stderr.strip()[-120:]}; after: " \
           f"{reaction(flight, k, time.monotonic(), 8.0)}"


def drop_mavlink(flight: LocalFlight, k: int) -> str:
    assert flight.mavlink_relay is not None
    t0 = time.monotonic()
    flight.mavlink_relay.drop(2.0)
    seen = reaction(flight, k, t0, 10.0)
    if "failsafe" in seen:
        answer = flight.one_shot("resume", str(k))
        seen += f"; resume: {answer.stdout.strip() or answer.stderr.strip()[-120:]}"
    return seen


def partition(flight: LocalFlight, k: int) -> str:
    assert flight.zenoh_relay is not None
    t0 = time.monotonic()
    flight.zenoh_relay.cut(3.0)
    return reaction(flight, k, t0, 15.0)


def delay(flight: LocalFlight, k: int) -> str:
    assert flight.zenoh_relay is not None
    t0 = time.monotonic()
    flight.zenoh_relay.impair(delay=0.3)
    time.sleep(20.0)
    flight.zenoh_relay.impair()
    return reaction(flight, k, t0, 20.0)


def stale_peer(flight: LocalFlight, k: int) -> str:
    others = [f"tcp/127.0.0.1:{flight.zen + j}" for j in range(1, flight.n + 1) if j != k]
    peer = RawPeer(SWARM, others, flight.zenoh_config)
    t0 = time.monotonic()
    try:
        peer.stale_poses(k, age=6.0)  # past the 5 s limit (5.0: a coin toss on the clocks)
        time.sleep(6.0)
    finally:
        peer.close()
    time.sleep(1.0)
    assert flight.observer is not None
    other = 1 if k != 1 else 2
    seen = flight.observer.latest(other)
    stale = seen.status.dropped.get("pose.stale", 0) if seen else 0
    return f"{peer.sent} stale poses of {k}; agent {other} counts pose.stale={stale}; " \
           f"agent {k}: {reaction(flight, k, t0, 8.0)}"


def junk(flight: LocalFlight, k: int) -> str:
    peer = RawPeer(SWARM, [f"tcp/127.0.0.1:{flight.zen + j}" for j in range(flight.n + 1)],
                   flight.zenoh_config)
    t0 = time.monotonic()
    try:
        peer.spray(junk_payloads(SWARM, time.time()), 3.0)
    finally:
        peer.close()
    time.sleep(1.0)
    assert flight.observer is not None
    seen = flight.observer.latest(k)
    dropped = sum(seen.status.dropped.values()) if seen else 0
    return f"{peer.sent} junk messages; agent {k} dropped {dropped}; " \
           f"{reaction(flight, k, t0, 8.0)}"


FAULTS: dict[str, tuple[Callable[[LocalFlight, int], str], int | None]] = {
    # kind -> (inject, the agent it must hit: None = a random swarming one)
    "sigkill_agent": (kill_agent, None),
    "sigstop_agent": (freeze_agent, None),
    "mavlink_drop": (drop_mavlink, MAVLINK_RELAYED),
    "zenoh_partition": (partition, ZENOH_RELAYED),
    "zenoh_delay": (delay, ZENOH_RELAYED),
    "stale_stamps": (stale_peer, None),
    "junk": (junk, None),
}


# ---------------------------------------------------------------------------- resources


class Sampler(threading.Thread):
    """Every `period` s: each agent process's CPU (% of one core since the last sample)
    and RSS (MB)."""

    def __init__(self, flight: LocalFlight, period: float = 10.0) -> None:
        super().__init__(daemon=True)
        self.flight, self.period = flight, period
        self.rows: list[dict[str, float]] = []
        self.stop = threading.Event()
        self.t0 = time.monotonic()

    def _read(self) -> dict[int, tuple[float, float]]:
        out = {}
        for name, child in list(self.flight.children.items()):
            if not name.startswith("agent-") or not child.running:
                continue
            pid = child.process.pid
            try:
                stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                rss = int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * os.sysconf(
                    "SC_PAGE_SIZE") / 1e6
            except (OSError, IndexError):
                continue
            out[pid] = ((int(stat[11]) + int(stat[12])) / CLOCK_TICKS, rss)
        return out

    def run(self) -> None:
        last, last_t = self._read(), time.monotonic()
        while not self.stop.wait(self.period):
            now_read, now = self._read(), time.monotonic()
            cpu = [100.0 * (c - last[p][0]) / (now - last_t) for p, (c, _) in now_read.items()
                   if p in last]
            rss = [r for _, r in now_read.values()]
            if cpu and rss:
                self.rows.append({"t": now - self.t0, "cpu_mean": sum(cpu) / len(cpu),
                                  "cpu_max": max(cpu), "rss_mean": sum(rss) / len(rss),
                                  "rss_max": max(rss)})
            last, last_t = now_read, now


# ---------------------------------------------------------------------------- main


def _held_by_a_fault(status: Status) -> bool:
    """In failsafe, or in hold because the watchdog braked a stalled loop (not a mission hold)."""
    return status.state == "failsafe" or (
        status.state == "hold" and "watchdog braked" in status.reason)


class TakenBack(TypedDict):
    """A `mission resume` round before a fault: when (s since swarm-on) and the agents
    taken back, with the reason each was held for."""

    t: float
    agents: dict[int, str]


class InjectedFault(TypedDict):
    """A fault injected: when (s since swarm-on), which, on what agent (None: skipped, no
    agent swarming) and the reaction seen."""

    t: float
    kind: str
    agent: int | None
    reaction: str


def take_back(flight: LocalFlight, at: float) -> TakenBack:
    """Before each fault: `mission resume` for every agent found in failsafe for a reason
    no fault of ours explains (a fleet-wide offboard loss when the SITL process stalls on
    a loaded machine), or held by its watchdog after a stalled loop (a junk flood on a busy
    machine), as an operator would; printed and kept in soak.json."""
    assert flight.observer is not None
    held = {k: seen.status.reason for k in range(1, flight.n + 1)
            if (seen := flight.observer.latest(k)) and _held_by_a_fault(seen.status)}
    if held:
        print(f"soak: t {at:6.0f} s  taking back agents: {held}", flush=True)
        with ThreadPoolExecutor(max_workers=len(held)) as pool:
            list(pool.map(lambda k: flight.one_shot("resume", str(k)), held))
    return {"t": at, "agents": held}


def swarming(flight: LocalFlight, tries: int = 3) -> float:
    """`flight.wait_swarming`; an agent that went to failsafe at swarm-on (on a loaded
    machine the SITL process can stall past the offboard timeouts) gets `mission resume`,
    as an operator would, up to `tries` times. Printed: it is part of the figures."""
    for attempt in range(1, tries + 1):
        try:
            return flight.wait_swarming(300.0)
        except AssertionError as error:
            if attempt == tries:
                raise
            assert flight.observer is not None
            failed = [k for k in range(1, flight.n + 1)
                      if (seen := flight.observer.latest(k)) and seen.status.state == "failsafe"]
            print(f"soak: swarm-on {attempt} failed ({str(error)[:160]}...); agents in "
                  f"failsafe {failed}: mission resume", flush=True)
            with ThreadPoolExecutor(max_workers=max(1, len(failed))) as pool:
                answers = pool.map(lambda k: flight.one_shot("resume", str(k)), failed)
                for k, answer in zip(failed, answers, strict=True):
                    print(f"soak:   resume {k}: {answer.stdout.strip()[-100:]}", flush=True)
    raise AssertionError("unreachable")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agents", type=int, default=10)
    parser.add_argument("--duration", type=float, default=1200.0, help="mission s (default 1200)")
    parser.add_argument("--every", type=float, default=60.0, help="s between faults (about)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    if args.agents < 4:
        parser.error("--agents: at least 4 (the relayed vehicles are 2 and 3)")
    out = args.out or Path(tempfile.mkdtemp(prefix="soak-"))
    rng = random.Random(args.seed)
    mission = soak_mission(args.agents, args.duration)
    warm_up(out, mission)
    sims = simulated(out, mission, range(3))
    print("soak: the simulator: " + "; ".join(
        f"seed {r['seed']} min d_min {r['min_dmin']:.2f} m, {r['pairs_below_3m']} pairs below 3 m"
        for r in sims), flush=True)
    plan = FlightPlan("soak", mission, zenoh_relay=ZENOH_RELAYED,
                      mavlink_relay=MAVLINK_RELAYED)
    flight = LocalFlight(out / "flight", plan)
    injected: list[InjectedFault] = []
    recoveries: list[TakenBack] = []
    expected_exit: dict[str, int | None] = {}
    started = time.monotonic()
    sampler = Sampler(flight)
    try:
        flight.start()
        swarm_on = swarming(flight)
        print(f"soak: {args.agents} agents swarming after {swarm_on - started:.0f} s; "
              f"run directory {out}", flush=True)
        sampler.start()
        next_at = swarm_on + args.every + rng.uniform(-15.0, 15.0)
        while next_at < swarm_on + args.duration - 45.0:
            time.sleep(max(0.0, next_at - time.monotonic()))
            if not flight.children["ground"].running:
                break
            recoveries.append(take_back(flight, time.monotonic() - swarm_on))
            kind = rng.choice(sorted(FAULTS))
            inject, target = FAULTS[kind]
            k = target if target is not None else _swarming(flight, rng, {MAVLINK_RELAYED})
            if k is None:
                seen = "skipped: no agent swarming"
            else:
                at = time.monotonic() - swarm_on
                print(f"soak: t {at:6.0f} s  {kind} on agent {k} ...", flush=True)
                if kind == "sigkill_agent":  # the process it kills (restarts get new names)
                    expected_exit[flight.children[f"agent-{k}"].name] = -signal.SIGKILL
                seen = inject(flight, k)
            injected.append({"t": time.monotonic() - swarm_on, "kind": kind, "agent": k,
                             "reaction": seen})
            print(f"soak:          {seen}", flush=True)
            next_at = max(time.monotonic() + 10.0,
                          next_at + args.every + rng.uniform(-15.0, 15.0))
        report = flight.finish(args.duration + 400.0)
    finally:
        sampler.stop.set()
        flight.close()
    expected = {name: 0 for name in report.exit_codes} | expected_exit
    unexpected = {n: c for n, c in report.exit_codes.items() if c != expected[n]}
    down = {k: bool(s and s.landed and not s.armed) for k, s in report.vehicles.items()}
    result = {
        "agents": args.agents, "duration": args.duration, "seed": args.seed,
        "wall": time.monotonic() - started,
        "crashes": {"tracebacks": report.tracebacks, "unexpected_exit_codes": unexpected},
        "pairs_below_3m": report.pairs_below_3m, "closest_pair": report.closest_pair,
        "simulator": sims,
        "landed_and_disarmed": f"{sum(down.values())}/{len(down)}",
        "faults": injected, "resources": sampler.rows,
        "taken_back": [r for r in recoveries if r["agents"]],
        "outcome": (report.summary or {}).get("outcome"),
    }
    (out / "soak.json").write_text(json.dumps(result, indent=2, default=str))
    print(f"\nsoak: {args.agents} agents, {args.duration:.0f} s mission, seed {args.seed}, "
          f"wall {result['wall']:.0f} s, outcome {result['outcome']}")
    print(f"crashes: {len(report.tracebacks)} tracebacks {sorted(report.tracebacks)}, "
          f"unexpected exit codes {unexpected}")
    print(f"pairs below 3 m: {len(report.pairs_below_3m)} (closest {report.closest_pair:.2f} m); "
          f"the simulator's min d_min {min(r['min_dmin'] for r in sims):.2f}-"
          f"{max(r['min_dmin'] for r in sims):.2f} m over {len(sims)} seeds")
    print(f"landed and disarmed at the end: {result['landed_and_disarmed']}")
    print(f"taken back (mission resume, not after a fault): {result['taken_back']}")
    print("faults:")
    by_kind: dict[str, int] = {}
    for fault in injected:
        by_kind[fault["kind"]] = by_kind.get(fault["kind"], 0) + 1
        print(f"  t {fault['t']:6.0f} s  {fault['kind']:15s} agent {fault['agent']}: "
              f"{fault['reaction']}")
    print("  by kind: " + ", ".join(f"{k} {n}" for k, n in sorted(by_kind.items())))
    print("agent CPU (% of one core) and RSS (MB) over time:")
    print("      t   cpu mean   cpu max   rss mean   rss max")
    for row in sampler.rows[:: max(1, len(sampler.rows) // 20)]:
        print(f"  {row['t']:5.0f}   {row['cpu_mean']:8.1f}  {row['cpu_max']:8.1f}"
              f"   {row['rss_mean']:8.1f}  {row['rss_max']:8.1f}")
    print(f"written: {out / 'soak.json'}")
    ok = not report.tracebacks and not unexpected and not report.pairs_below_3m and all(
        down.values())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
