"""What a rehearsal's fault injector, operator and actions reach of it: the `Stage`
(`runner.Rehearsal` is the one implementation), its agent nodes and the operator's desk.
Times are the world's virtual seconds unless named mission time (s after swarm on)."""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from visswarm_fly.agent.agent import Agent
from visswarm_fly.fadar.codec import Codec
from visswarm_fly.ground.one_shot import Answer
from visswarm_fly.mission.faults import Fault
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rehearsal.bus import Bus, BusSession
from visswarm_fly.rehearsal.model_vehicle import FleetModel, ModelVehicle
from visswarm_fly.rehearsal.virtual_loop import NodeLoop, World


@dataclass
class AgentNode:
    """One agent's node: its loop, session, vehicle model and the task running it."""

    agent_id: int
    loop: NodeLoop
    session: BusSession
    agent: Agent
    vehicle: ModelVehicle | None = None
    task: asyncio.Task[int] | None = None
    boots: int = 1


@dataclass(frozen=True)
class Answered:
    """A one-shot command the operator gave and what it got (mission time s)."""

    t: float
    kind: str
    agents: tuple[int, ...]
    answer: Answer


class OperatorDesk(Protocol):
    """The operator's node as an action sees it (`operator.Operator`)."""

    def mission_time(self) -> float: ...
    def session(self) -> BusSession: ...
    def record(self, answered: Answered) -> None: ...


class Stage(Protocol):
    """A running rehearsal as its faults, its operator and its actions see it."""

    @property
    def mission(self) -> Mission: ...
    @property
    def out_dir(self) -> Path: ...
    @property
    def swarm(self) -> str: ...
    @property
    def faults(self) -> tuple[Fault, ...]: ...
    @property
    def codecs(self) -> dict[str, Codec]: ...  # node name -> its codec
    @property
    def world(self) -> World: ...
    @property
    def bus(self) -> Bus: ...
    @property
    def fleet(self) -> FleetModel: ...
    @property
    def agents(self) -> dict[int, AgentNode]: ...
    @property
    def operator(self) -> OperatorDesk: ...
    def restart_agent(self, agent_id: int) -> AgentNode: ...


__all__ = ["AgentNode", "Answered", "OperatorDesk", "Stage"]
