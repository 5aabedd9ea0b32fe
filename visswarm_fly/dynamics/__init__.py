"""The one vehicle model, flown by the simulator (`sim/physics.py`) and the SITL stub
(`sitl/physics.py`): a point-mass double integrator per vehicle (docs/model.md, "Vehicle").

Per step of `dt` s, the command c (m/s²) held over the substeps of a control tick:

  c      <- c clipped to |c| <= accel, |c_xy| <= horizontal_accel,
            -down_accel <= c_z <= up_accel
  a      <- c                                   (lag = 0)
  a      <- a + (c - a)(1 - exp(-dt / lag))      (first-order thrust lag, lag > 0)
  g      <- g e^(-dt/tau_g) + sigma_g sqrt(1 - e^(-2 dt/tau_g)) N(0, 1)   (gusts, per axis)
  v      <- v + (a + w_steady + g) dt            (- gravity on z when there is no thrust)
  v      <- v clipped to |v| <= speed, |v_xy| <= horizontal_speed,
            -descent_speed <= v_z <= climb_speed      (only with thrust)
  p      <- p + v dt, then the hard planes: walls (held on the face, the velocity into it
            dropped, an arrival counted) and the ground z = ground (held; vertical velocity
            into it dropped; with ground friction, all velocity unless the command lifts)

Frame: any with z up (the simulator's local ENU; the stub negates its NED z). No project
imports but this package: the SITL stub may use it (docs/architecture.md).
"""

from visswarm_fly.dynamics.kernel import GRAVITY
from visswarm_fly.dynamics.vehicles import Limits, ModelConfig, Vehicles
from visswarm_fly.dynamics.wind import GustNoise, WindConfig

__all__ = ["GRAVITY", "GustNoise", "Limits", "ModelConfig", "Vehicles", "WindConfig"]
