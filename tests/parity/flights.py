"""Real flights for the parity tests: per flight a SITL stub fleet, one onboard agent per
vehicle and the ground station (`mission run`), all separate processes, real MAVSDK and
real Zenoh on loopback (`--insecure`: security is not the subject here); a few flights
side by side (`fly_all`), each on its own ports (randomised in 18000-20999, checked free,
never shared) and swarm name; and the same mission simulated (in-process).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tests.machine import machine_paused, machine_slow
from tests.ports import PARITY, free_port_block
from visswarm_fly.demo.orchestra import SITL_LISTEN_OFFSET, _zenoh_args
from visswarm_fly.demo.processes import Child, ProcessGroup
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.sim.runner import Simulation

PORT_RANGE = PARITY
# The SITL stub's fleet for the parity flights (`sitl --fleet`): its default vehicle (a
# 0.1 s first-order thrust lag, no wind; its ground holds with friction), and PX4's
# offboard-loss timeout raised from 1 s to 5 s: on a loaded 2-core machine a stub starved
# for a second is the machine, not the subject (one parity flight lost offboard so).
FLEET: dict[str, Any] = {"lag": 0.1, "wind": None, "params": {"COM_OF_LOSS_T": 5.0}}


def with_stub_vehicle(data: dict[str, Any]) -> dict[str, Any]:
    """The mission with the stub fleet's vehicle settings in its `sim:` section."""
    vehicle = {"lag": FLEET["lag"], "ground_friction": True}
    if FLEET["wind"] is not None:
        vehicle["wind"] = FLEET["wind"]
    return {**data, "sim": {**data.get("sim", {}), **vehicle}}


@dataclass
class Flight:
    """One flight's processes; `summary()` once the ground station has left."""

    name: str
    mission: Path
    agents: int
    out: Path
    group: ProcessGroup
    ground: Child | None = None
    _ports: list[range] = field(default_factory=list)

    @property
    def running(self) -> bool:
        return self.ground is not None and self.ground.running

    def summary_or_none(self) -> dict[str, Any] | None:
        path = self.out / "run" / "summary.json"
        return dict(json.loads(path.read_text())) if path.is_file() else None

    def summary(self) -> dict[str, Any]:
        path = self.out / "run" / "summary.json"
        assert path.is_file(), self.logs()
        return dict(json.loads(path.read_text()))

    def logs(self) -> str:
        """The tail of the ground station's output (what went wrong, for a failure)."""
        path = self.out / "logs" / "ground.log"
        return path.read_text(errors="replace")[-4000:] if path.exists() else "no ground log"


def _block(count: int, taken: list[range]) -> int:
    for _ in range(100):
        base = free_port_block(count, *PORT_RANGE)
        block = range(base, base + count)
        if not any(set(block) & set(t) for t in taken):
            taken.append(block)
            return base
    raise RuntimeError("no free port block for a parity flight")


def start_flight(name: str, data: dict[str, Any], out: Path, taken: list[range]) -> Flight:
    """Write the mission, start SITL, agents and ground station; return at once."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "mission.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    agents = len(load_mission(path).agent_ids)
    mav = _block(SITL_LISTEN_OFFSET + agents, taken)
    zen = _block(agents + 1, taken)
    swarm = f"parity-{name}"
    group = ProcessGroup(out / "logs")
    flight = Flight(name, path, agents, out, group)
    fleet = out / "fleet.yaml"
    fleet.write_text(yaml.safe_dump(FLEET), encoding="utf-8")
    group.start("sitl", ["sitl", "--fleet", str(fleet), "--count", str(agents),
                         "--base-port", str(mav)])  # fmt: skip
    for k in range(1, agents + 1):
        group.start(f"agent-{k}", [
            "agent", "--id", str(k), "--connect", f"udpin://0.0.0.0:{mav + k - 1}",
            "--swarm", swarm, "--log-dir", str(out / "logs" / f"agent-{k}"),
            *_zenoh_args(zen, k, agents),
        ])  # fmt: skip
    flight.ground = group.start("ground", [
        "mission", "run", str(path), "--out", str(out / "run"), "--swarm", swarm,
        "--ready-timeout", "180", *_zenoh_args(zen, 0, agents),
    ])  # fmt: skip
    return flight


# What an agent reports when the machine, not the mission, failed it: an autopilot call
# that timed out (MAVSDK's arm, takeoff, offboard or land), a stale own position or a
# stalled loop, an autopilot link that timed out (a starved SITL stub or agent on a loaded
# 2-core machine).
MACHINE_ERRORS = (
    "Error: TIMEOUT",
    "own position stale",
    "own position unknown",
    "control loop stalled",
    "autopilot link",  # lost / back: the SITL stub's process starved past the link timeout
)


def machine_failure(summary: dict[str, Any] | None) -> str:
    """Why a flight did not fly its mission because the machine was too slow ("" = it did,
    or it failed otherwise): every agent error is one of MACHINE_ERRORS, never a refusal,
    another safety reaction or a crash."""
    if summary is None:
        return "no summary"
    errors = list(summary.get("agent_errors", {}).values())
    if not errors:
        return ""
    if all(any(m in e for m in MACHINE_ERRORS) for e in errors):
        return "; ".join(sorted(set(errors)))
    return ""


def fly_all(
    missions: dict[str, dict[str, Any]],
    root: Path,
    parallel: int,
    timeout: float,
    retries: int = 1,
) -> dict[str, Flight]:
    """Fly every mission, `parallel` at a time (each on its own ports), until every ground
    station has left; a flight still running after `timeout` s is stopped (the station
    first: it lands everyone). A flight that the machine failed (`machine_failure`), paused
    (`machine_paused`) or starved (`machine_slow`) flies again, up to `retries` times, in a
    fresh directory. Every process is stopped on the way out."""
    taken: list[range] = []
    waiting = [(name, data, 0) for name, data in missions.items()]
    flights: dict[str, Flight] = {}
    attempts: dict[str, int] = {}
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            # Looked at once ended (the same snapshot decides the end: a flight that ended
            # after it is looked at on the next pass, never left unlooked at).
            ended = {name for name, flight in flights.items() if not flight.running}
            for name in sorted(ended):
                flight = flights[name]
                if flight.ground is None or attempts[name] >= retries:
                    continue
                flight.group.stop_all()  # its agents write their run logs' summaries
                why = (machine_failure(flight.summary_or_none()) or machine_paused(flight.out)
                       or machine_slow(flight.out))  # fmt: skip
                flight.ground = None  # looked at
                if why:
                    print(f"parity flight {name}: the machine failed it ({why}): again")
                    waiting.append((name, missions[name], attempts[name] + 1))
            while waiting and sum(f.running for f in flights.values()) < parallel:
                name, data, attempt = waiting.pop(0)
                attempts[name] = attempt
                out = root / (name if attempt == 0 else f"{name}-again-{attempt}")
                flights[name] = start_flight(name, data, out, taken)
            if not waiting and ended == set(flights):
                break
            time.sleep(1.0)
        assert not waiting, f"not flown within {timeout:.0f} s: {[n for n, _, _ in waiting]}"
    finally:
        for flight in flights.values():
            if flight.ground is not None:
                flight.group.stop([flight.ground], grace=20.0)  # lands everyone, writes
            flight.group.stop_all()
    return flights


def simulate(data: dict[str, Any], out: Path) -> dict[str, Any]:
    """The same mission in the simulator; its summary."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "mission.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return dict(Simulation(load_mission(path), out / "run", plots=False).run().summary)
