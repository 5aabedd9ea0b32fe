"""A real flight for the parity test: a SITL stub fleet, one onboard agent per vehicle and
the ground station (`mission run`), all separate processes, real MAVSDK and real Zenoh on
loopback (`--insecure`: security is not the subject here), on its own ports (randomised in
18000-20999, checked free) and swarm name; and the same mission simulated (in-process).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from tests.ports import PARITY, free_port_block
from visswarm_fly.demo.orchestra import SITL_LISTEN_OFFSET, _zenoh_args
from visswarm_fly.demo.processes import Child, ProcessGroup
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.sim.runner import Simulation

PORT_RANGE = PARITY
# The SITL stub's fleet for the parity flights (`sitl --fleet`): its default vehicle (a
# 0.1 s first-order thrust lag, no wind; its ground holds with friction) and its shipped
# parameters.
FLEET: dict[str, Any] = {"lag": 0.1, "wind": None}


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


def fly(name: str, data: dict[str, Any], out: Path, timeout: float) -> Flight:
    """Fly the mission once, until its ground station has left; a flight still running
    after `timeout` s is stopped (the station first: it lands everyone). Every process is
    stopped on the way out."""
    flight = start_flight(name, data, out, [])
    try:
        assert flight.ground is not None
        flight.ground.process.wait(timeout)
    finally:
        if flight.ground is not None and flight.ground.running:
            flight.group.stop([flight.ground], grace=20.0)  # lands everyone, writes
        flight.group.stop_all()
    return flight


def simulate(data: dict[str, Any], out: Path) -> dict[str, Any]:
    """The same mission in the simulator; its summary."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "mission.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return dict(Simulation(load_mission(path), out / "run", plots=False).run().summary)
