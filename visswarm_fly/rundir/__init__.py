"""The run directory: what a simulated or a real flight leaves behind.

Written by `visswarm-fly sim`, `demo` and `mission run`; read back by `visswarm-fly plot`
and `visswarm-fly compare` (several runs aligned at a step: `compare`, `compare_plot`).

    out/
      trajectory.csv   t,id,x,y,z,vx,vy,vz          (s, -, m local ENU, m/s)
      metrics.csv      t,dmin,davgmin,polarization,vx,vy,vz,speed,com_x,com_y,com_z
      summary.json     mission, agents, duration, min_dmin, mean_davgmin, pairs_below_3m,
                       steps_fired [{index, time, how, name, action, target|release}], final_com
                       (centre of mass of every agent's last known position, landed ones
                       too), version, ...
      metrics.png      distances (3 m safety line), polarization, swarm speed; fired steps
                       named in a strip above the panels
      trajectory.png   top view of every path, a marker every 5 s; leaders apart from
                       followers, targets starred, ids at the track ends

The API (small and stable; the ground station records real flights with it):

    from visswarm_fly.rundir import RunWriter
    writer = RunWriter(out_dir, mission_name, agent_ids)
    writer.add_trajectory(t, ids, positions, velocities)   # one row per agent given
    writer.add_metrics(t, positions, velocities, ids=None) # one metrics row -> SwarmMetrics
                                            # (candidates=...: a range pre-filter to reuse)
    writer.record(t, ids, positions, velocities)           # both of the above
    writer.mark_step(t, index, how, name="", action=None) # a fired mission step
    summary = writer.close(extra={...})                    # summary.json + plots

`how` is "at", "after", "condition" or "timeout". Rows are streamed to disk as they come
(nothing grows with the run's length except the set of close pairs), with fixed float
formatting (`%.4f`) so that equal inputs give byte-identical files. Per tick the rows are
one compiled call (`csv_rows`, exactly what the %-format gives) and the metrics are
`core.metrics.metrics_and_close_pairs` (the one implementation). `redraw(run_dir)`
draws both pictures again from the CSVs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from visswarm_fly.rundir.writer import SAFETY_DISTANCE, RunWriter, read_summary

__all__ = ["SAFETY_DISTANCE", "RunWriter", "read_summary"]


def __getattr__(name: str) -> object:
    # Lazy: the writer pulls in numba and the compiled metrics, which `visswarm-fly plot
    # --help` (and every other command's --help, through the CLI's table) should not pay for.
    if name in __all__:
        from visswarm_fly.rundir import writer

        return getattr(writer, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
