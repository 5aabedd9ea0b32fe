"""The run directory's table format: the columns of trajectory.csv and metrics.csv.

The writer (`rundir.writer`) writes them, every reader (`rundir.reading`, the plots, the
replay page, `compare`, the sweeps) reads them by these names. Units: t in s; positions
(x, y, z, com_*) in m, local ENU about the mission origin; velocities (vx, vy, vz, speed) in
m/s; dmin, davgmin and the closest approaches in m; polarization in [0, 1].
"""

from __future__ import annotations

TRAJECTORY_COLUMNS = ("t", "id", "x", "y", "z", "vx", "vy", "vz")
METRICS_COLUMNS = (
    "t", "dmin", "davgmin", "polarization", "vx", "vy", "vz", "speed", "com_x", "com_y", "com_z",
)

# With a world (mission `world`), after those: the closest approaches (m) and contacts so far.
WORLD_METRICS_COLUMNS = ("closest_obstacle", "closest_outsider", "contacts")

__all__ = ["METRICS_COLUMNS", "TRAJECTORY_COLUMNS", "WORLD_METRICS_COLUMNS"]
