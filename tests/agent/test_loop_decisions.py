"""The loop's pure per-tick decisions with injected facts: vehicle events, airborne safety."""

from __future__ import annotations

import numpy as np
import pytest

from visswarm_fly.agent.telemetry import VehicleSnapshot
from visswarm_fly.agent.vehicle_events import VehicleEvent, vehicle_event
from visswarm_fly.decisions.lifecycle import State
from visswarm_fly.decisions.safety import Reaction, airborne_verdict
from visswarm_fly.decisions.setpoint_authority import SetpointAuthority
from visswarm_fly.mission.schema import BoxFence, FlightConfig

FLYING = VehicleSnapshot(connected=True, armed=True, in_air=True, relative_alt=5.0,
                         flight_mode="HOLD")


def snap(**changes: object) -> VehicleSnapshot:
    return VehicleSnapshot(**{**vars(FLYING), **changes})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("state", "s", "commanding", "confirmed", "event"),
    [
        (State.TAKING_OFF, snap(relative_alt=4.6), False, False, VehicleEvent.AIRBORNE),
        (State.TAKING_OFF, snap(relative_alt=4.4), False, False, None),  # below 90 %
        (State.TAKING_OFF, snap(flight_mode="TAKEOFF"), False, False, None),  # still climbing
        (State.TAKING_OFF, snap(armed=False, in_air=False), False, False, None),
        (State.HOLD, snap(armed=False), False, False, VehicleEvent.LANDED),
        (State.FAILSAFE, snap(armed=False), False, False, VehicleEvent.LANDED),
        (State.LANDING, snap(in_air=False), False, False, VehicleEvent.LANDED),
        (State.HOLD, snap(in_air=False), False, False, None),  # armed on the ground: not yet
        (State.IDLE, snap(armed=False, in_air=False), False, False, None),
        (State.SWARM, snap(flight_mode="OFFBOARD"), True, False, VehicleEvent.OFFBOARD_CONFIRMED),
        (State.SWARM, snap(flight_mode="OFFBOARD"), True, True, None),
        (State.SWARM, snap(flight_mode="HOLD"), True, False, None),  # not yet switched
        (State.GOTO, snap(flight_mode="POSCTL"), True, True, VehicleEvent.OFFBOARD_LOST),
        (State.SWARM, snap(flight_mode="POSCTL"), False, True, None),  # not commanding
    ],
)
def test_vehicle_event(state: State, s: VehicleSnapshot, commanding: bool, confirmed: bool,
                       event: VehicleEvent | None) -> None:
    authority = SetpointAuthority(commanding=commanding, offboard_confirmed=confirmed)
    assert vehicle_event(state, s, 5.0, authority) is event


FLIGHT = FlightConfig(
    pose_timeout=0.5, ground_hold_after=3.0, ground_land_after=10.0,
    geofence=BoxFence(min=(-50.0, -50.0, 0.0), max=(50.0, 50.0, 30.0)),
)
HERE = np.array([1.0, 2.0, 10.0])


@pytest.mark.parametrize(
    ("commanding", "heard", "stamp", "position", "reaction", "reason"),
    [
        (True, 99.0, 99.9, HERE, Reaction.OK, ""),
        (True, 89.0, 99.9, HERE, Reaction.LAND, "ground station silent for 11.0 s"),
        (False, 89.0, 99.9, HERE, Reaction.LAND, "ground station silent for 11.0 s"),
        (True, 95.0, 99.9, HERE, Reaction.HOLD, "ground station silent for 5.0 s"),
        (False, 95.0, 99.9, HERE, Reaction.OK, ""),  # holding already: nothing to stop
        (True, 99.0, 98.0, HERE, Reaction.HOLD, "own position stale: 2.00 s old"),
        (True, 99.0, None, None, Reaction.HOLD, "own position invalid: no position"),
        (True, 99.0, 99.9, np.array([0.0, 0.0, 31.0]), Reaction.HOLD,
         "outside geofence at (0.0, 0.0, 31.0)"),  # above the ceiling
        (False, 99.0, 98.0, HERE, Reaction.OK, ""),
    ],
)
def test_airborne_verdict(commanding: bool, heard: float, stamp: float | None,
                          position: object, reaction: Reaction, reason: str) -> None:
    v = airborne_verdict(100.0, commanding, heard, stamp, position, FLIGHT)  # type: ignore[arg-type]
    assert (v.reaction, v.reason) == (reaction, reason)


def test_pose_carries_the_state_and_a_stale_position_is_never_sent() -> None:
    from visswarm_fly.agent.publishing import PosePublisher

    state = ["landing"]
    poses = PosePublisher(3, None, None, lambda: state[0], lambda: 0.5, print)  # type: ignore[arg-type]
    fix = snap(position=np.array([1.0, 2.0, 10.0]), position_stamp=99.8, lat=50.0, lon=14.0,
               alt=310.0, velocity_ned=(1.0, 0.0, 0.0), fix_type=3)
    pose = poses.pose_of(fix, now=100.0, wall=1.7e9)
    assert pose is not None and pose.state == "landing" and pose.id == 3 and pose.seq == 1
    assert pose.stamp == pytest.approx(1.7e9 - 0.2)  # stamped when the fix arrived
    state[0] = "swarm"
    assert poses.pose_of(fix, now=100.2, wall=1.7e9).state == "swarm"  # type: ignore[union-attr]
    assert poses.pose_of(fix, now=100.4, wall=1.7e9) is None  # 0.6 s old > pose_timeout
    assert poses.pose_of(snap(position=None), now=100.0, wall=1.7e9) is None
