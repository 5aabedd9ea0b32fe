"""The rehearsal's vehicle model lets go of the setpoint stream on `hold_now` as the real
`agent.vehicle.Vehicle` does: at once, whether or not the autopilot link is up (with the link
cut the hold itself cannot reach the autopilot; nothing is re-sent when it comes back)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from visswarm_fly.mission.loader import load_mission
from visswarm_fly.rehearsal.model_vehicle import FleetModel
from visswarm_fly.rehearsal.runner import STUB_LAG_S
from visswarm_fly.rehearsal.virtual_loop import World
from visswarm_fly.sitl.params import ParameterTable

DEMO = Path(__file__).resolve().parents[2] / "mission" / "demo.yaml"


@pytest.mark.parametrize("link_up", [True, False])
def test_hold_now_releases_the_stream_with_the_link_up_or_cut(link_up: bool) -> None:
    mission = load_mission(DEMO)
    fleet = FleetModel(World().clock)
    fleet.add(1, mission.origin, np.zeros(3), ParameterTable(), STUB_LAG_S)
    vehicle = fleet.vehicle(1, mission)
    vehicle.authority.loop_takes_stream()
    assert vehicle.authority.current.stream_held  # premise: the loop holds it
    vehicle.link_up = link_up
    vehicle.hold_now()
    assert not vehicle.authority.current.stream_held
