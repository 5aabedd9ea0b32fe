"""An agent does not take off under a vehicle in the air, on virtual time with the
shipped code (tests/rehearsal/swarm.py).

A take-off climbs straight up and a climbing vehicle is not drawn by its peers, so a peer
hovering over the spot would be hit from below. Agent 1 flies to 1 m from agent 2's spot;
agent 2's takeoff is refused with the reason (`decisions.safety.takeoff_blocker`); once agent
1 is back over its own spot (6 m away) the same takeoff is accepted. The simulator
refuses it alike (tests/sim/test_refusals.py).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.agent.harness import land, swarm_on, take_off, write_mission
from tests.rehearsal.swarm import VirtualSwarm

pytestmark = pytest.mark.timeout(120)

SPOT_2 = (6.0, 0.0)  # m ENU: agent 2's home (the harness's homes are 6 m apart along east)


def _aside(swarm: VirtualSwarm) -> float:
    """Vehicle 1's horizontal distance from agent 2's spot, m."""
    x, y, _ = swarm.position_enu(1)
    return math.hypot(x - SPOT_2[0], y - SPOT_2[1])


def test_no_takeoff_under_a_vehicle_in_the_air(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 2)
    with VirtualSwarm(mission, 2, tmp_path) as swarm:
        ground = swarm.ground
        ground.wait_for(2, lambda s: s.state == "idle", 30.0, "agent 2 idle")
        take_off(ground, 1)
        swarm_on(ground, 1)
        over = ground.command(1, "target", position=(SPOT_2[0] - 1.0, 0.0, 5.0))
        assert over.ack is not None and over.ack.accepted, over.ack
        ground.wait_for(1, lambda s: _aside(swarm) < 1.5, 60.0, "over agent 2's spot")
        ground.wait_for(2, lambda s: 1 in s.neighbours, 5.0, "agent 1 heard")

        refused = ground.command(2, "takeoff", altitude=5.0)
        assert refused.ack is not None and not refused.ack.accepted
        assert refused.ack.reason.startswith("takeoff refused: agent 1 is in the air"), (
            refused.ack.reason)
        assert "(clearance 3 m)" in refused.ack.reason
        assert refused.state == "idle" and not refused.in_air
        assert swarm.model(2).on_ground and not swarm.model(2).armed  # nothing reached it

        back = ground.command(1, "target", position=(0.0, 0.0, 5.0))
        assert back.ack is not None and back.ack.accepted, back.ack
        ground.wait_for(1, lambda s: _aside(swarm) > 4.0, 60.0, "clear of the spot")
        take_off(ground, 2)  # accepted now, and airborne
        land(ground, 2)
        land(ground, 1)
