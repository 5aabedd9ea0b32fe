"""The mission file as frozen dataclasses: one format for the simulator and for real flight.

Every position is local ENU about the mission origin (metres); times in seconds. The
loader (`visswarm_fly.mission.loader`) fills these from YAML and validates them; nothing
else builds a `Mission` from a file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from visswarm_fly.core.obstacles import World
from visswarm_fly.core.params import ControllerConfig, ObservationConfig
from visswarm_fly.dynamics import ModelConfig, WindConfig

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Origin:
    """Geodetic origin of local ENU (WGS-84): degrees and metres above mean sea level."""

    lat: float = 50.0764
    lon: float = 14.4180
    alt: float = 300.0


def grid_positions(shape: tuple[int, int, int], spacing: float, center: Vec3) -> tuple[Vec3, ...]:
    """The places of a `start: grid` (local ENU, m): ids run along x first, then y, then z,
    `spacing` apart, the whole grid centred on `center`."""
    nx, ny, nz = shape
    return tuple(
        (
            center[0] + (ix - (nx - 1) / 2) * spacing,
            center[1] + (iy - (ny - 1) / 2) * spacing,
            center[2] + (iz - (nz - 1) / 2) * spacing,
        )
        for iz in range(nz)
        for iy in range(ny)
        for ix in range(nx)
    )


@dataclass(frozen=True)
class SwarmConfig:
    """The agents: ids 1..agents, and where they start (id k at start_positions[k-1])."""

    agents: int
    radius: float
    start_positions: tuple[Vec3, ...]
    jitter: float = 0.0  # m, uniform offset per axis added by the simulator


@dataclass(frozen=True)
class SimConfig:
    """Simulator timing, limits (docs/model.md, section 6) and vehicle model (docs/model.md).

    `lag`, `wind` and `ground_friction` default to the model's point mass (no lag, calm,
    sliding ground); the SITL stub flies with lag 0.1 s and friction. `wind` is local ENU.
    """

    duration: float = 120.0
    physics_hz: int = 120
    control_hz: int = 30
    max_speed: float = 5.0
    max_accel: float = 5.0
    seed: int = 0
    lag: float = 0.0  # s, first-order thrust lag time constant (0: none)
    wind: WindConfig | None = None  # disturbance acceleration, m/s² ENU; None: calm
    ground_friction: bool = False  # on the ground without a lifting command: stop

    def model(self) -> ModelConfig:
        """The vehicle model settings these ask for."""
        return ModelConfig(lag=self.lag, wind=self.wind, ground_friction=self.ground_friction)


@dataclass(frozen=True)
class BoxFence:
    """Geofence: an axis-aligned box in local ENU, m."""

    min: Vec3
    max: Vec3

    def contains(self, p: Vec3) -> bool:
        (x0, y0, z0), (x, y, z), (x1, y1, z1) = self.min, p, self.max  # 3 each, or ValueError
        return x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1


@dataclass(frozen=True)
class CylinderFence:
    """Geofence: a vertical cylinder about `center` (x, y) from `floor` up to `ceiling`, m."""

    center: tuple[float, float]
    radius: float
    ceiling: float
    floor: float = -1.0

    def contains(self, p: Vec3) -> bool:
        dx, dy = p[0] - self.center[0], p[1] - self.center[1]
        return dx * dx + dy * dy <= self.radius**2 and self.floor <= p[2] <= self.ceiling


@dataclass(frozen=True)
class FlightConfig:
    """Real-flight settings: limits and the timeouts of every failure reaction."""

    takeoff_altitude: float = 10.0  # m above home
    max_speed: float = 3.0  # m/s, horizontal and vertical speed of the swarm
    max_accel: float = 3.0  # m/s², clamp of every acceleration setpoint
    peer_timeout: float = 0.5  # s, a neighbour older than this is forgotten
    # s after its last pose that a peer fallen silent while drawn is still drawn where it
    # was last heard (its autopilot holds it there; fadar.neighbour_table); 0: off
    silent_peer_hold: float = 60.0
    pose_timeout: float = 0.5  # s, own position older than this: hold
    ground_hold_after: float = 5.0  # s of ground-station silence before holding
    ground_land_after: float = 20.0  # s of ground-station silence before landing
    stall_timeout: float = 0.2  # s without a control tick before the watchdog brakes
    brake_time: float = 1.0  # s of braking velocity setpoint before hold
    # s, the worst clock synchronisation `swarm on`/`resume` accept (agent.clock): the
    # uncertainty of the autopilot-time offset, or the host clock's distance from it
    max_clock_offset: float = 0.25
    geofence: BoxFence | CylinderFence | None = None


@dataclass(frozen=True)
class FadarConfig:
    """The shared positions (FADAR): mission key `observation.fadar`, for the whole swarm.

    `rate`: Hz at which every agent publishes its pose (flight and simulator). `compensate`:
    draw each neighbour where it is now, its shared position moved by its velocity over the
    pose's age (`fadar.compensation`), and also by half its estimated acceleration times
    the age squared when `extrapolate` is "acceleration" (the default "velocity": first
    order only, as the contract's `compensate` reads); a pose older than `horizon` s is then
    not drawn.
    `delay` (s), `jitter` (s, uniform ±) and `loss` (fraction of poses) are the simulator's
    model of the network (`sim.shared_positions`); a flight has the real network instead.
    """

    rate: float = 10.0  # Hz
    delay: float = 0.0  # s, simulator only
    jitter: float = 0.0  # s, simulator only
    loss: float = 0.0  # fraction 0..1, simulator only
    compensate: bool = True
    horizon: float = 0.5  # s
    extrapolate: str = "velocity"  # or "acceleration"

    @property
    def second_order(self) -> bool:
        """Whether compensation extrapolates with the peers' estimated accelerations too."""
        return self.extrapolate == "acceleration"

    @property
    def ideal(self) -> bool:
        """Whether the simulator draws the true positions at once (its default, the paper's
        scenarios): the default rate and no delay, jitter or loss. Any other setting turns its
        model of the shared positions on (`sim.shared_positions`)."""
        return (self.rate, self.delay, self.jitter, self.loss) == (FadarConfig.rate, 0.0, 0.0, 0.0)

    def flight_settings(self) -> dict[str, object]:
        """The part an agent flies with (the settings hash; delay/jitter/loss are sim only)."""
        settings: dict[str, object] = {"rate": self.rate, "compensate": self.compensate,
                                    "horizon": self.horizon}
        if self.second_order:  # the default leaves the hash of earlier missions as it was
            settings["extrapolate"] = self.extrapolate
        return settings


@dataclass(frozen=True)
class At:
    """Fires at mission time `time` (s)."""

    time: float


@dataclass(frozen=True)
class After:
    """Fires `delay` seconds after the previous step fired (mission start for the first)."""

    delay: float


@dataclass(frozen=True)
class Until:
    """Fires when every condition given holds, or when `timeout` runs out (s after the
    previous step)."""

    com_within: float | None = None  # m, centre of mass to the last target position
    speed_below: float | None = None  # m/s, |v_swarm|
    timeout: float | None = None


Trigger = At | After | Until


@dataclass(frozen=True)
class TargetAction:
    """Give agents a target position, or a direction goal (unit vector), making them leaders.

    `here` (the file's `position: here`): each agent's target is where it is when the step
    reaches it (m, local ENU), so it holds its place under the target PID."""

    agents: tuple[int, ...]
    position: Vec3 | None = None
    direction: Vec3 | None = None
    here: bool = False


@dataclass(frozen=True)
class ReleaseAction:
    """Drop the agents' target: they become followers."""

    agents: tuple[int, ...]


@dataclass(frozen=True)
class SpeedAction:
    """Switch self-propulsion on or off (optionally with a new target speed, m/s)."""

    agents: tuple[int, ...]
    on: bool
    target: float | None = None


@dataclass(frozen=True)
class SwarmAction:
    """Switch the swarm controller on or off."""

    agents: tuple[int, ...]
    on: bool


@dataclass(frozen=True)
class TakeoffAction:
    """Take off and climb to `altitude` (m, local ENU z)."""

    agents: tuple[int, ...]
    altitude: float


@dataclass(frozen=True)
class LandAction:
    """Land: descend to the ground and leave the swarm."""

    agents: tuple[int, ...]


Action = TargetAction | ReleaseAction | SpeedAction | SwarmAction | TakeoffAction | LandAction


@dataclass(frozen=True)
class Step:
    """One mission step: wait for `trigger`, then do `action`."""

    index: int
    trigger: Trigger
    action: Action
    name: str = ""


@dataclass(frozen=True)
class AgentGroup:
    """Per-group overrides (flight configs): the settings of `agents` differ from the swarm's."""

    agents: tuple[int, ...]
    controller: ControllerConfig
    observation: ObservationConfig
    sim: SimConfig


@dataclass(frozen=True)
class Mission:
    """A whole mission file, validated."""

    name: str
    source: str  # the file it came from (for messages)
    swarm: SwarmConfig
    origin: Origin
    observation: ObservationConfig
    controller: ControllerConfig
    sim: SimConfig
    flight: FlightConfig
    steps: tuple[Step, ...] = ()
    groups: tuple[AgentGroup, ...] = field(default=())
    fadar: FadarConfig = field(default=FadarConfig())
    faults: tuple[str, ...] = ()  # fault specs a rehearsal injects (`mission.faults`)
    # Obstacles and outsiders (`mission.world`); None: an empty sky, as before the key existed.
    world: World | None = None

    @property
    def agent_ids(self) -> tuple[int, ...]:
        return tuple(range(1, self.swarm.agents + 1))

    def _group_of(self, agent_id: int) -> AgentGroup | None:
        for group in self.groups:
            if agent_id in group.agents:
                return group
        return None

    def controller_for(self, agent_id: int) -> ControllerConfig:
        group = self._group_of(agent_id)
        return group.controller if group else self.controller

    def observation_for(self, agent_id: int) -> ObservationConfig:
        group = self._group_of(agent_id)
        return group.observation if group else self.observation

    def sim_for(self, agent_id: int) -> SimConfig:
        group = self._group_of(agent_id)
        return group.sim if group else self.sim

    def settings_hash(self, agent_id: int) -> str:
        """Short hash of the controller and observation settings `agent_id` flies with
        (computed once per agent: every status carries it, at 2 Hz)."""
        cache: dict[int, str] = self.__dict__.setdefault("_settings_hashes", {})
        if agent_id not in cache:
            cache[agent_id] = self._settings_hash(agent_id)
        return cache[agent_id]

    def _settings_hash(self, agent_id: int) -> str:
        blob = json.dumps(
            {
                "controller": _plain(self.controller_for(agent_id)),
                "observation": _observation_plain(self.observation_for(agent_id)),
                "flight": _plain(self.flight),
                "origin": _plain(self.origin),
                # Only when not the defaults, so the hashes of older missions do not change.
                **(
                    {"fadar": self.fadar.flight_settings()}
                    if self.fadar.flight_settings() != FadarConfig().flight_settings()
                    else {}
                ),
                **({"world": _plain(self.world)} if self.world is not None else {}),
            },
            sort_keys=True,
        )
        return hashlib.sha256(blob.encode()).hexdigest()[:12]


def _plain(value: object) -> object:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _fields_of(value)
    return value


def _fields_of(value: DataclassInstance) -> dict[str, object]:
    """A dataclass's fields for the hash, its type's name under `_type`."""
    return {"_type": type(value).__name__, **dataclasses.asdict(value)}


_CLASS_FIELDS = ("obstacle", "outsider")  # ObservationConfig's per-class responses


def _observation_plain(observation: ObservationConfig) -> dict[str, object]:
    """The observation settings for the hash: a class not drawn (None) is left out, so that
    the hashes of missions without a world stay what they were."""
    plain = _fields_of(observation)
    for key in _CLASS_FIELDS:
        if plain.get(key, 0) is None:
            del plain[key]
    return plain
