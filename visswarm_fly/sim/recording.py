"""A simulation's record in its run directory (`rundir.RunWriter`): each control tick,
every agent into trajectory.csv and the drawn agents into metrics.csv (with a mission
`world`, its closest approaches and contacts too: `core.world.WorldWatch`); each step
fired; and at the end summary.json with the simulator's own fields (`run_fields`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from visswarm_fly.core.world import WorldController, WorldWatch
from visswarm_fly.mission.interpreter import Order
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rundir import RunWriter
from visswarm_fly.rundir.refusals import Refusal
from visswarm_fly.sim.groups import ControllerGroup
from visswarm_fly.sim.mode_masks import ModeMasks
from visswarm_fly.sim.physics import PointMasses

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class TickRecorder:
    """Writes one simulation's ticks and steps through `writer` (see the module docstring):
    positions and velocities from `body` (m, m/s, local ENU), the drawn agents from
    `masks`, world time t in s of mission time."""

    def __init__(
        self,
        writer: RunWriter,
        ids: IntArray,
        body: PointMasses,
        masks: ModeMasks,
        world: WorldWatch | None,
        groups: list[ControllerGroup],
    ) -> None:
        self.writer = writer
        self.ids = ids
        self.body = body
        self.masks = masks
        self.world = world
        self.groups = groups

    def record(self, t: float) -> tuple[FloatArray | None, float | None]:
        """Write tick `t`; return the swarm's centre of mass and speed (None: no swarm)."""
        b, masks, writer = self.body, self.masks, self.writer
        writer.add_trajectory(t, self.ids, b.p, b.v)
        masks.index_swarm(b.p)  # the metrics reuse its range pre-filter lists
        candidates = masks.index.candidates(masks.members)
        world = None if self.world is None else self._watch_world(t)
        if masks.all_in_swarm:
            now = writer.add_metrics(t, b.p, b.v, ids=self.ids, candidates=candidates, world=world)
        else:
            members = masks.members
            now = writer.add_metrics(
                t, b.p[members], b.v[members], ids=self.ids[members], candidates=candidates,
                world=world,
            )
        if now is None:
            return None, None
        return now.com, now.speed

    def _watch_world(self, t: float) -> tuple[float, float, int]:
        """The outsiders of tick `t` into every controller's picture; this tick's world
        metrics over the agents in the air (closest obstacle m, closest outsider m, contacts)."""
        assert self.world is not None
        traffic = self.world.outsiders_at(t)
        for group in self.groups:
            assert isinstance(group.controller, WorldController)
            group.controller.outsiders = traffic
        obstacle, outsider = self.world.measure(self.body.p, np.flatnonzero(self.masks.moving))
        return obstacle, outsider, self.world.contacts

    def mark_step(self, order: Order) -> None:
        """The step `order` fired, at its time."""
        assert order.step is not None
        self.writer.mark_step(order.time, order.step.index, order.how, order.step.name,
                              action=order.step.action)

    def close(self, extra: dict[str, object], plots: bool) -> dict[str, object]:
        """Finish the files with `extra` in summary.json; the summary written."""
        return self.writer.close(extra, plots=plots)


def run_fields(
    mission: Mission,
    end: str,
    interrupted: bool,
    wall_events: int,
    refused: Sequence[Refusal],
    sim_time: float,
    wall: float,
) -> dict[str, object]:
    """summary.json's simulator fields, in their order: how the run ended (`end`:
    "duration", "landed" or "interrupted"), the run's settings, the walls' events, the
    refusals, the simulated time `sim_time` s and the wall-clock time `wall` s it took."""
    m = mission
    t = sim_time
    return {
        "end": end,
        "interrupted": interrupted,
        "seed": m.sim.seed,
        "radius": m.swarm.radius,  # m, the spheres `visswarm-fly view` draws
        "physics_hz": m.sim.physics_hz,
        "control_hz": m.sim.control_hz,
        "wall_events": wall_events,
        "steps_total": len(m.steps),
        "refused": [r.as_json() for r in refused],
        "sim_time": round(t, 4),
        "wall_time": round(wall, 3),
        "real_time_factor": round(t / wall, 2) if wall > 0 else None,
    }


__all__ = ["TickRecorder", "run_fields"]
