"""What an agent is started with: its options (`AgentOptions`, from the command line) and
its ports (`AgentPorts`: time, blocking calls, the autopilot and the watchdog, the machine's
or a rehearsal's). Rates in Hz, timeouts in s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from visswarm_fly.agent.autopilot_port import AutopilotPort
from visswarm_fly.agent.clock import ClockSource
from visswarm_fly.agent.heap import freeze_heap
from visswarm_fly.agent.vehicle import Limits, Vehicle
from visswarm_fly.agent.watchdog import Watchdog
from visswarm_fly.fadar.codec import PLAIN, Codec
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.mission.physical import DEFAULT_LIMITS, HardLimits
from visswarm_fly.mission.schema import Mission
from visswarm_fly.timebase import SYSTEM_CLOCK, BlockingRunner, Clock, on_a_thread


@dataclass(frozen=True)
class AgentOptions:
    agent_id: int
    connect: str  # MAVSDK connection URL, e.g. udpin://0.0.0.0:14540
    swarm: str
    mission_path: str | None
    zenoh: ZenohSettings
    log_dir: str | None = None
    connect_timeout: float = 30.0
    control_hz: float = 30.0
    clock: ClockSource = "autopilot"  # agent.clock: the autopilot's GNSS time, or the host's
    status_hz: float = 2.0
    codec: Codec = PLAIN  # how every message is sealed and opened (fadar/codec.py)
    # The agent's own bounds (--max-radius, --max-altitude): no mission or command widens
    # them; a mission reaching beyond them is refused, a point beyond them too.
    limits: HardLimits = DEFAULT_LIMITS
    # Secure mode takes a handed-out mission only with a geofence, unless this is set
    # (--allow-no-geofence, loud): then the hard limits alone bound it.
    allow_no_geofence: bool = False


def mavsdk_vehicle(options: AgentOptions, mission: Mission) -> AutopilotPort:
    """The real autopilot port: MAVSDK on `options.connect`."""
    flight = mission.flight
    heading_rate = mission.observation_for(options.agent_id).heading_rate
    return Vehicle(
        options.connect,
        mission.origin,
        Limits(flight.max_accel, flight.max_speed),
        direct_setpoints=heading_rate != 0.0,
        swarm_ids=mission.agent_ids,
    )


@dataclass(frozen=True)
class AgentPorts:
    """How the agent reaches time, blocking calls, its autopilot and its watchdog: the
    machine's (the defaults) or a rehearsal's (virtual time, the vehicle model in
    process, a watchdog on the loop). The agent's decisions are the same with either."""

    clock: Clock = SYSTEM_CLOCK
    run_blocking: BlockingRunner = on_a_thread
    vehicle: Callable[[AgentOptions, Mission], AutopilotPort] = mavsdk_vehicle
    watchdog: type[Watchdog] = Watchdog
    settle_heap: Callable[[], None] = freeze_heap  # once, before the watchdog starts


__all__ = ["AgentOptions", "AgentPorts", "mavsdk_vehicle"]
