"""One agent's control step: the core swarm controller with N = 1.

`SwarmStep` is the onboard use of `core.SwarmController` with N = 1 — the same code and
configuration as the simulator (visual controller, drag, target PID, altitude band, walls,
turning limiter, speed), so nothing about the model is re-implemented here. Input: own
position and velocity (ENU about the mission origin, m, m/s), heading ψ (rad), and the
neighbours' positions (ENU, m) from the FADAR table; output: a world acceleration (ENU
m/s², already norm-clamped by the core to `flight.max_accel`) and the heading rate to fly.

With a mission `world` the controller is the simulator's `core.world.WorldController` with
N = 1: the mission's obstacles (W) and the outsiders handed in before each step
(`set_outsiders`) drawn into the picture with the observation's classes, each answered by
its own law. Without one it is exactly the plain `SwarmController`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visswarm_fly.core.obstacles import TrafficState, obstacle_arrays
from visswarm_fly.core.swarm_controller import SwarmController
from visswarm_fly.core.world import WorldController
from visswarm_fly.mission.schema import Mission

FloatArray = NDArray[np.float64]


def controller_of(mission: Mission, agent_id: int, rng: np.random.Generator) -> SwarmController:
    """`agent_id`'s controller for N = 1: a `WorldController` with the mission's obstacles
    when the mission has a `world`, else the plain `SwarmController`."""
    args = (mission.controller_for(agent_id), mission.observation_for(agent_id), 1,
            mission.flight.max_accel, rng)
    if mission.world is None:
        return SwarmController(*args)
    return WorldController(*args, obstacle_arrays(mission.world.obstacles))


class SwarmStep:
    """The swarm controller of one agent (`agent_id`), with the mission's settings for it."""

    def __init__(self, mission: Mission, agent_id: int, seed: int | None = None) -> None:
        self.mission = mission
        self.agent_id = agent_id
        self.rng = np.random.default_rng(seed if seed is not None else agent_id)
        self.controller = controller_of(mission, agent_id, self.rng)
        self.controller.set_active(None, False)
        self.target: tuple[float, float, float] | None = None
        self.direction: tuple[float, float, float] | None = None
        self._warm_up()

    def _warm_up(self) -> None:
        """Run one step of a scratch controller with the same settings now.

        The core's compiled kernels load from numba's cache on their first call: up to a
        second on a busy machine. Made here (at start and at a mission hand-out, on the
        ground), that load never falls in the first 30 Hz tick after swarm on, where the
        watchdog would see a stalled loop and hold the vehicle. With a world the scratch
        step draws the mission's obstacles and one outsider too (the semantic kernels).
        The agent's own controller and random stream are untouched.
        """
        scratch = controller_of(self.mission, self.agent_id, np.random.default_rng(0))
        if isinstance(scratch, WorldController):
            scratch.outsiders = TrafficState(
                np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64),
                np.array([[0.0, 5.0, 10.0]]), np.ones(1),
            )
        scratch.set_active(None, True)
        scratch.set_target(None, (0.0, 0.0, 10.0))
        scratch.step(
            np.array([[0.0, 0.0, 10.0]]),
            np.zeros((1, 3)),
            np.zeros(1),
            np.array([[3.0, 0.0, 10.0]]),
            np.array([0, 1], dtype=np.int64),
            1.0 / 30.0,
        )

    @property
    def heading_rate(self) -> float:
        """rad/s, CCW (ENU): the mission's sweep of the free heading."""
        return float(self.controller.heading_rates[0])

    @property
    def sees_world(self) -> bool:
        """True when the picture has the mission's world in it (a mission `world`)."""
        return isinstance(self.controller, WorldController)

    def set_outsiders(self, outsiders: TrafficState) -> None:
        """The outsiders to draw from the next `step` on (centres W m, radii m); nothing
        without a world."""
        if isinstance(self.controller, WorldController):
            self.controller.outsiders = outsiders

    def start(self) -> None:
        """Swarm on: fresh PIDs and no target or direction (the start rule: a follower)."""
        self.controller.set_active(None, False)
        self.controller.set_active(None, True)
        self.release()

    def resume(self) -> None:
        """Back into the swarm with fresh PIDs, keeping the target, direction or follower role."""
        self.controller.set_active(None, False)
        self.controller.set_active(None, True)

    def stop(self) -> None:
        self.controller.set_active(None, False)

    def set_target(self, position: tuple[float, float, float]) -> None:
        self.controller.set_target(None, position)
        self.target, self.direction = position, None

    def set_direction(self, direction: tuple[float, float, float]) -> None:
        self.controller.set_direction(None, direction)
        self.target, self.direction = None, direction

    def release(self) -> None:
        self.controller.release(None)
        self.target = self.direction = None

    def set_speed(self, on: bool, target: float | None) -> None:
        self.controller.set_speed(None, on, target)

    def step(
        self,
        position: ArrayLike,
        velocity: ArrayLike,
        heading: float,
        neighbours: ArrayLike,
        dt: float,
    ) -> FloatArray:
        """World acceleration (3,) m/s² for this agent; neighbours (K, 3) ENU m."""
        others = np.asarray(neighbours, dtype=float).reshape(-1, 3)
        starts = np.array([0, len(others)], dtype=np.int64)
        accel = self.controller.step(
            np.asarray(position, dtype=float).reshape(1, 3),
            np.asarray(velocity, dtype=float).reshape(1, 3),
            np.array([heading]),
            others,
            starts,
            dt,
        )
        return np.asarray(accel[0], dtype=float)
