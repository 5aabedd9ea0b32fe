"""The model core (docs/model.md): pure numpy and numba, no I/O, no clocks, no networking.

Public API:

    from visswarm_fly.core import render_observation, visual_acceleration
"""

from visswarm_fly.core.observation import render_observation
from visswarm_fly.core.visual import visual_acceleration

__all__ = ["render_observation", "visual_acceleration"]
