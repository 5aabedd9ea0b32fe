"""Carrying out a rehearsal's faults (`mission.faults` specs) on a node of its own.

Each fault acts on whole nodes, as on processes and links: a kill stops the agent's node
for good and closes its session (its tokens go at once), a freeze stops it for D s, a link
cut stops its vehicle's telemetry and setpoints, the ground's and a partition's cut the
bus. `FaultInjector.report()` says, for each fault, what each node concerned was doing
when it began, when it ended and 5 s later (summary.json `faults`); once the ground
station lands everyone, the pilot lands any vehicle whose agent is dead.
"""

from __future__ import annotations

import asyncio
from typing import TYPE_CHECKING

from visswarm_fly.mission.faults import Fault
from visswarm_fly.rehearsal.stage import Stage

if TYPE_CHECKING:
    from visswarm_fly.ground.station import MissionStation

AFTER_S = 5.0  # s after a fault's end at which the reaction is looked at once more


class FaultInjector:
    """Runs a rehearsal's faults on its `faults` node; `report()` says what each did."""

    def __init__(self, rehearsal: Stage) -> None:
        self.rehearsal = rehearsal
        self.loop = rehearsal.world.node("faults")
        self.reports: list[dict[str, object]] = []
        self.landed_by_pilot: list[dict[str, object]] = []  # vehicles whose agent was gone

    def schedule(self, station: MissionStation) -> None:
        for fault in sorted(self.rehearsal.faults, key=lambda f: (f.at, f.spec)):
            self.loop.create_task(self._run(fault, station), name=fault.spec)
        if self.rehearsal.faults:
            self.loop.create_task(self._pilot(station), name="pilot")

    async def _pilot(self, station: MissionStation) -> None:
        """The pilot lands, with a ground tool (NAV_LAND), every vehicle left in the air
        without a running agent once the ground station lands everyone."""
        r = self.rehearsal
        while not station.landing:
            await asyncio.sleep(0.1)
        for agent_id in sorted(r.agents):
            node, model = r.agents[agent_id], r.fleet.models[agent_id]
            if node.loop.dead and not model.on_ground:
                model.land()
                self.landed_by_pilot.append(
                    {"agent": agent_id, "t": round(r.world.now - (station.t0 or 0.0), 3)})

    async def _run(self, fault: Fault, station: MissionStation) -> None:
        clock = self.rehearsal.world.clock
        while station.t0 is None:  # mission time starts at swarm on
            await asyncio.sleep(0.05)
        await asyncio.sleep(max(0.0, station.t0 + fault.at - clock.monotonic()))
        report: dict[str, object] = {"fault": fault.spec, "kind": fault.kind, "t": fault.at,
                                     "duration": fault.duration}
        self.reports.append(report)
        report["at_start"] = self._look(fault)
        self._begin(fault)
        if fault.duration > 0.0:
            await asyncio.sleep(fault.duration)
            self._end(fault)
        report["at_end"] = self._look(fault)
        await asyncio.sleep(AFTER_S)
        report[f"{AFTER_S:g}_s_later"] = self._look(fault)

    def _begin(self, fault: Fault) -> None:
        r, bus = self.rehearsal, self.rehearsal.bus
        if fault.kind in ("kill", "restart"):
            node = r.agents[fault.agents[0]]
            r.world.kill(node.loop)
            node.session.close()  # its sockets close with it: the peers see it gone
            node.agent.log.close()  # and it writes nothing more
            if fault.kind == "restart":
                r.restart_agent(fault.agents[0])
        elif fault.kind == "freeze":
            node = r.agents[fault.agents[0]]
            r.world.freeze(node.loop, fault.duration)
            bus.stall(node.session.name)
        elif fault.kind == "link":
            vehicle = r.agents[fault.agents[0]].vehicle
            if vehicle is not None:
                vehicle.link_up = False
        elif fault.kind == "ground":
            bus.down("ground")
        else:
            for a, b in _across(fault.groups):
                bus.cut(f"agent-{a}", f"agent-{b}")

    def _end(self, fault: Fault) -> None:
        r, bus = self.rehearsal, self.rehearsal.bus
        if fault.kind == "freeze":
            bus.unstall(r.agents[fault.agents[0]].session.name)
        elif fault.kind == "link":
            vehicle = r.agents[fault.agents[0]].vehicle
            if vehicle is not None:
                vehicle.link_up = True
        elif fault.kind == "ground":
            bus.up("ground")
        elif fault.kind == "partition":
            for a, b in _across(fault.groups):
                bus.mend(f"agent-{a}", f"agent-{b}")

    def _look(self, fault: Fault) -> dict[str, dict[str, object]]:
        """What each agent the fault concerns (every agent, for the ground and partitions)
        is doing now: its lifecycle state and reason, and its vehicle's mode."""
        r = self.rehearsal
        ids = fault.agents if fault.kind in ("kill", "restart", "freeze", "link") else tuple(
            r.agents)
        seen: dict[str, dict[str, object]] = {}
        for agent_id in ids:
            node = r.agents[agent_id]
            model = r.fleet.models[agent_id]
            control = node.agent.control
            seen[str(agent_id)] = {
                "process": "dead" if node.loop.dead else (
                    "frozen" if node.loop.frozen_until > r.world.now else "running"),
                "state": None if control is None else str(control.life.state),
                "reason": None if control is None else control.life.reason,
                "vehicle_mode": model.mode.name, "armed": model.armed,
                "on_ground": model.on_ground,
                "position": [round(c, 3) for c in r.fleet.position_enu(agent_id,
                                                                       r.mission.origin)],
            }
        return seen

    def report(self) -> list[dict[str, object]]:
        return list(self.reports)


def _across(groups: tuple[tuple[int, ...], ...]) -> list[tuple[int, int]]:
    return [(a, b) for i, g in enumerate(groups) for h in groups[i + 1 :] for a in g for b in h]
