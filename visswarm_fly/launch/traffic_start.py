"""Scripted traffic on the mission's clock: the SITL stub reports a mission's
`world.traffic` (as ADSB_VEHICLE) with path time 0 at the mission's time 0.

The stub cannot know when the mission starts (after arming, take-off and the flight to
the start, whose length varies), so a launcher starts it with `--mission M
--traffic-start signal` (no outsider reported until then) and sends it SIGUSR1 when the
ground station's log says the swarm is on (`SWARM_ON`, mission time 0, within the 0.2 s
the launcher polls at). A mission without traffic changes nothing.
"""

from __future__ import annotations

import signal
from pathlib import Path

from visswarm_fly.launch.processes import Child, ProcessGroup
from visswarm_fly.mission.schema import Mission

SWARM_ON = "switching the swarm on: done"  # the ground log's line at mission time 0


def has_traffic(mission: Mission) -> bool:
    """Whether the mission scripts outsiders (`world.traffic`)."""
    return mission.world is not None and bool(mission.world.traffic)


def sitl_traffic_args(mission: Mission, mission_file: Path) -> list[str]:
    """The stub's arguments for the mission's traffic (none without traffic)."""
    if not has_traffic(mission):
        return []
    return ["--mission", str(mission_file), "--traffic-start", "signal"]


class TrafficStart:
    """Sends the stub SIGUSR1 once, when `ground_log` first shows `SWARM_ON` (`poll`)."""

    def __init__(self, mission: Mission, group: ProcessGroup, ground_log: Path) -> None:
        self.pending = has_traffic(mission)
        self.group, self.ground_log = group, ground_log
        self._offset = 0
        self._tail = ""

    def poll(self, sitl: Child | None) -> bool:
        """True when the signal was sent now."""
        if not self.pending or sitl is None or not self.ground_log.exists():
            return False
        with open(self.ground_log, encoding="utf-8", errors="replace") as f:
            f.seek(self._offset)
            text = f.read()
            self._offset = f.tell()
        seen, self._tail = self._tail + text, text[-len(SWARM_ON) :]
        if SWARM_ON not in seen:
            return False
        self.group.signal(sitl, signal.SIGUSR1)
        self.pending = False
        return True
