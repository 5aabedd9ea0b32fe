"""Start, watch and stop the demo's processes; report the flight.

Ports (`launch.ports`): MAVLink vehicle i sends to 127.0.0.1:M+i and listens on M+40+i
(M = 14540 when free, else a free block); Zenoh uses the loopback layout of `fadar.session`
on a free TCP block Z..Z+N (ground station Z, agent k Z+k).

Secure by default: the demo makes fresh keys in `<run dir>/keys/` (the master copy
`master/` with the swarm CA, and each node's own directory `ground/`, `agent-<k>/` with its
key only) and runs every node with `--keys` on its own directory: TLS with mutual
authentication on tls/127.0.0.1:Z+k, the swarm's access control, signed messages.
`--insecure` runs them all without (plain tcp/, loud warnings in every log).
"""

from __future__ import annotations

import datetime as dt
import json
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType

from visswarm_fly.dashboard.server import new_token
from visswarm_fly.dashboard.serving import TOKEN_ENV, dashboard_url
from visswarm_fly.demo.landing_watch import wait_until_down
from visswarm_fly.demo.scaled import scaled_mission_text
from visswarm_fly.fadar.codec import INSECURE_WARNING
from visswarm_fly.json_value import JsonObject
from visswarm_fly.launch.ports import SITL_LISTEN_OFFSET, mavlink_base, zenoh_args, zenoh_base
from visswarm_fly.launch.processes import Child, ProcessGroup
from visswarm_fly.launch.traffic_start import TrafficStart, sitl_traffic_args
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.security.keydir import DEFAULT_HOSTS, GROUND, agent_name, init_keydir
from visswarm_fly.security.node import export_node


def make_demo_keys(out: Path, agents: int) -> Path:
    """Fresh keys under `<out>/keys/` (mode 0700) for the ground station and agents
    1..agents (CA, certificates for 127.0.0.1 and localhost, valid 30 days): the master
    copy `master/` (what `keys init` makes: the CA's key and every node's) and each node's
    own directory `ground/`, `agent-<k>/` exported from it (`keys export`: ca.pem, the
    certificates, that node's key only), which is what the node runs on. Returns
    `<out>/keys`; node N's directory is `<out>/keys/N`."""
    path = out / "keys"
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    path.chmod(0o700)
    now = dt.datetime.now(dt.UTC)
    master = init_keydir(path / "master", range(1, agents + 1), DEFAULT_HOSTS, now, 30)
    for node in (GROUND, *(agent_name(k) for k in range(1, agents + 1))):
        export_node(master.path, node, path / node, now)
    return path


class _Tail:
    """Echo new lines of a growing log file (the ground station's events) on a terminal."""

    def __init__(self, path: Path) -> None:
        self.path, self.offset = path, 0

    def poll(self) -> None:
        if not self.path.exists():
            return
        with open(self.path, encoding="utf-8", errors="replace") as f:
            f.seek(self.offset)
            text = f.read()
            self.offset = f.tell()
        for line in text.splitlines():
            print(f"  ground {line}", flush=True)


def verdict(summary: JsonObject) -> tuple[bool, list[str]]:
    """Safe = no pair ever closer than 3 m, everyone landed and disarmed."""
    problems = []
    if summary.get("pairs_below_3m") != 0:
        problems.append(f"pairs below 3 m: {summary.get('pairs_below_3m')}")
    if not summary.get("landed"):
        problems.append("not everyone landed")
    if not summary.get("disarmed"):
        problems.append("not everyone disarmed")
    return not problems, problems


def run_demo(
    mission_path: Path,
    agents: int,
    out: Path | None,
    timeout: float,
    swarm: str,
    insecure: bool = False,
    dashboard: str | None = None,
) -> int:
    tty = sys.stdout.isatty()
    out = out or Path("runs") / f"demo-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    keys = None if insecure else make_demo_keys(out, agents)
    mission_file = out / "mission.yaml"
    mission_file.write_text(scaled_mission_text(mission_path, agents), encoding="utf-8")
    mission = load_mission(mission_file)  # the scaled file must load (InputError: exit 2)
    mav = mavlink_base(agents)
    zen = zenoh_base(agents + 1, range(mav, mav + SITL_LISTEN_OFFSET + agents))
    logs = out / "logs"
    group = ProcessGroup(logs)
    interrupts = [0]

    def on_signal(signum: int, frame: FrameType | None) -> None:
        interrupts[0] += 1

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    if insecure:
        print(f"demo: {INSECURE_WARNING}", file=sys.stderr, flush=True)
    network = (
        f"Zenoh base port {zen}: ground station tls/127.0.0.1:{zen}, agent k on {zen}+k"
        f" (TLS, access control, signed messages; keys in {keys})"
        if keys is not None
        else f"Zenoh base port {zen}: ground station tcp/127.0.0.1:{zen}, agent k on {zen}+k"
        " (INSECURE: no TLS, no access control, no signatures)"
    )
    print(f"demo: {agents} SITL vehicles on UDP {mav}+i; {network}; run directory {out}",
          flush=True)
    dashboard_env = None
    if dashboard:  # the demo makes the token to print the URL; the ground station uses it
        dashboard_env = {TOKEN_ENV: new_token()}
        print(f"demo: dashboard {dashboard_url(dashboard, dashboard_env[TOKEN_ENV])}", flush=True)
    started = time.monotonic()
    ground: Child | None = None
    ground_code: int | None = None
    landed_after: bool | None = None  # everyone landed after the ground station had left
    try:
        sitl = group.start("sitl", ["sitl", "--count", str(agents), "--base-port", str(mav),
                                    *sitl_traffic_args(mission, mission_file)])
        traffic = TrafficStart(mission, group, out / "ground.log")
        for k in range(1, agents + 1):
            group.start(
                f"agent-{k}",
                [
                    "agent",
                    "--id",
                    str(k),
                    "--connect",
                    f"udpin://0.0.0.0:{mav + k - 1}",
                    "--swarm",
                    swarm,
                    "--log-dir",
                    str(logs / f"agent-{k}"),
                    *zenoh_args(zen, k, agents, None if keys is None else keys / f"agent-{k}"),
                ],
            )
        ground = group.start(
            "ground",
            [
                "mission",
                "run",
                str(mission_file),
                "--out",
                str(out),
                "--swarm",
                swarm,
                "--ready-timeout",
                "90",
                *zenoh_args(zen, 0, agents, None if keys is None else keys / "ground"),
                *(["--dashboard", dashboard] if dashboard else []),
            ],
            env=dashboard_env,
        )
        ground_code, asked_to_land = _watch(group, ground, started, timeout, interrupts, tty, out,
                                            lambda: traffic.poll(sitl))
        if asked_to_land and interrupts[0] < 2 and not _summary(out).get("landed", True):
            print("demo: the ground station has left; waiting for the agents to land "
                  "(Ctrl-C again: stop now)", file=sys.stderr, flush=True)
            landed_after = wait_until_down(
                mission_file,
                zen,
                swarm,
                60.0,
                lambda: interrupts[0] >= 2,
                None if keys is None else keys / "ground",
            )
    finally:
        group.stop_all()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return _report(out, ground_code, time.monotonic() - started, landed_after)


def _watch(
    group: ProcessGroup,
    ground: Child,
    started: float,
    timeout: float,
    interrupts: list[int],
    tty: bool,
    out: Path,
    each_poll: Callable[[], object] = lambda: None,
) -> tuple[int | None, bool]:
    """Wait for the ground station; on timeout or Ctrl-C ask it to land everyone first;
    `each_poll` every 0.2 s (the traffic's start). Returns its exit status (None: it was
    stopped) and whether it was asked to land."""
    tail = _Tail(out / "ground.log") if tty else None
    asked_to_land = False
    land_deadline = float("inf")
    while ground.running:
        time.sleep(0.2)
        each_poll()
        if tail is not None:
            tail.poll()
        late = time.monotonic() - started > timeout
        if (interrupts[0] or late) and not asked_to_land:
            why = "interrupted" if interrupts[0] else f"timeout {timeout:.0f} s"
            print(f"demo: {why}: the ground station lands everyone", file=sys.stderr, flush=True)
            group.signal(ground, signal.SIGTERM)
            asked_to_land, land_deadline = True, time.monotonic() + 30.0
        if interrupts[0] >= 2 or time.monotonic() > land_deadline:
            print("demo: stopping everything now", file=sys.stderr, flush=True)
            return None, asked_to_land
        dead = [c.name for c in group.children if c is not ground and not c.running]
        if dead and not asked_to_land:
            print(
                f"demo: {', '.join(dead)} stopped early: see {out / 'logs'}",
                file=sys.stderr,
                flush=True,
            )
            group.signal(ground, signal.SIGTERM)
            asked_to_land, land_deadline = True, time.monotonic() + 30.0
    if tail is not None:
        tail.poll()
    return ground.process.returncode, asked_to_land


def _summary(out: Path) -> JsonObject:
    path = out / "summary.json"
    summary: JsonObject = json.loads(path.read_text()) if path.exists() else {}
    return summary


def _report(
    out: Path, ground_code: int | None, elapsed: float, landed_after: bool | None = None
) -> int:
    summary = _summary(out)
    if landed_after:  # the demo saw the landing the ground station left before
        summary = {**summary, "landed": True, "disarmed": True}
    safe, problems = verdict(summary) if summary else (False, ["no summary.json written"])
    keys = (
        "mission",
        "agents",
        "duration",
        "min_dmin",
        "mean_davgmin",
        "pairs_below_3m",
        "final_com",
        "outcome",
        "landed",
        "disarmed",
        "steps_fired",
    )
    print(f"run directory: {out}")
    print(json.dumps({k: summary[k] for k in keys if k in summary}, indent=2))
    if landed_after is not None:
        after = "yes" if landed_after else "NO"
        print(f"everyone landed and disarmed after the ground station left: {after}")
    print(f"flight safe: {'yes' if safe else 'NO'}" + ("" if safe else f" ({'; '.join(problems)})"))
    print(f"demo took {elapsed:.0f} s; logs in {out / 'logs'}", flush=True)
    return 0 if safe and ground_code == 0 else 1
