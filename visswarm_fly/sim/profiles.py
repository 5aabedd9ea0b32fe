"""The velocity profiles of the agents that no controller flies: the takeoff climb, the
landing descent, the goto flight and the hover brake (0 m/s). The simulator tracks them
with PROFILE_GAIN (its acceleration command, clipped to max_accel by the physics).
Velocities in m/s, positions in m, local ENU.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from visswarm_fly.sim.agents import CLIMB, DESCEND, GOTO

FloatArray = npt.NDArray[np.float64]

CLIMB_RATE = 1.5  # m/s, takeoff climb (PX4's default MPC_TKO_SPEED)
LAND_RATE = 1.0  # m/s, landing descent
PROFILE_GAIN = 4.0  # 1/s, velocity tracking of the takeoff/land/goto profiles and the hover brake
GOTO_GAIN = 0.8  # 1/s, goto velocity per metre still to fly (bounded by sim.max_speed)
CLIMB_GAIN = 0.8  # 1/s, climb velocity per metre still to climb (overdamped with PROFILE_GAIN)


def profile_velocities(
    mode: npt.NDArray[np.int8],
    positions: FloatArray,
    climb_to: FloatArray,
    goto_to: FloatArray,
    max_speed: FloatArray,
) -> FloatArray:
    """m/s (N, 3): the climb, landing and goto profiles' velocities (0: the hover brake),
    from each agent's motion mode, position (N, 3), climb altitude (N,) m, goto position
    (N, 3) and speed bound (N,) m/s."""
    desired = np.zeros((len(positions), 3))
    climbing, descending, going = mode == CLIMB, mode == DESCEND, mode == GOTO
    desired[climbing, 2] = np.clip(
        CLIMB_GAIN * (climb_to[climbing] - positions[climbing, 2]), -CLIMB_RATE, CLIMB_RATE
    )
    desired[descending, 2] = -LAND_RATE
    if going.any():
        v = GOTO_GAIN * (goto_to[going] - positions[going])
        norm = np.linalg.norm(v, axis=1, keepdims=True)
        cap = max_speed[going, None]
        desired[going] = np.where(norm > cap, v * cap / np.maximum(norm, 1e-12), v)
    return desired


__all__ = ["CLIMB_RATE", "GOTO_GAIN", "LAND_RATE", "PROFILE_GAIN", "profile_velocities"]
