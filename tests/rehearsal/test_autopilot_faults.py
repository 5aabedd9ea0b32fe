"""Autopilot-side faults, rehearsed at the shipped timeouts: one vehicle's MAVLink link cut
for 2 s, an agent frozen (SIGSTOP-like) for 3 s, each followed by the operator's
`mission resume 2`.

The expected reactions (docs/agent.md's failsafe table): the agent enters `failsafe` with a
reason naming the autopilot link within the link timeout (1 s), keeps publishing status,
and when the link is back reports the vehicle's real state (in the air, holding in the
autopilot's own mode) and accepts `resume`. A frozen agent: the autopilot's offboard-loss
failsafe (COM_OF_LOSS_T) holds the vehicle in place; once it runs again the agent reports
`failsafe` or `hold` with its reason (it never takes the vehicle back by itself), the ground
station shows it, and `mission resume 2` takes it back into the swarm.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.rehearsal.flight import RehearsedFlight, fault_mission
from visswarm_fly.decisions.autopilot_link import LINK_TIMEOUT
from visswarm_fly.rehearsal.operator import Action, operator_command
from visswarm_fly.rehearsal.runner import Rehearsal

pytestmark = pytest.mark.timeout(300)

FAULT_AT = 2.0  # s of mission time (the target step comes at 8 s)
TICK = 1 / 30  # s, the control loop's period at its default rate
AIRBORNE = ("hold", "swarm", "goto", "failsafe")


def _swarming_in_offboard(flight: RehearsedFlight, agent: int, since: float) -> float:
    return flight.observer.first(agent, lambda s: s.state == "swarm"
                                 and s.flight_mode == "OFFBOARD", since, "swarm again").at


def test_mavlink_cut_2_s_failsafe_then_back_and_resumed(tmp_path: Path) -> None:
    resume_at = FAULT_AT + 4.0
    flight = RehearsedFlight(tmp_path / "run", fault_mission(3, "mavlink-cut"),
                             faults=(f"link:2@{FAULT_AT:g}+2",),
                             actions=(operator_command(resume_at, "resume", (2,)),))
    summary = flight.run()
    cut = flight.t0 + FAULT_AT
    failsafe = flight.observer.first(2, lambda s: s.state == "failsafe", cut, "failsafe")
    assert failsafe.at - cut <= LINK_TIMEOUT + 0.5 + TICK, failsafe  # + a 2 Hz status
    assert "autopilot link" in failsafe.status.last_error, failsafe
    assert len(flight.observer.since(2, cut, cut + 2.0)) >= 3  # it publishes with the link down
    back = flight.observer.first(2, lambda s: s.in_air and s.armed
                                 and s.flight_mode not in ("", "OFFBOARD"), cut + 2.0,
                                 "the link back, in the air")
    assert back.at - cut < resume_at - FAULT_AT and back.status.state in AIRBORNE, back
    (answered,) = flight.rehearsal.operator.answers
    assert answered.answer.ok and answered.answer.lines == ("agent 2: resume accepted",)
    again = _swarming_in_offboard(flight, 2, flight.t0 + resume_at)
    assert again - (flight.t0 + resume_at) < 5.0
    assert "agent 2: resume accepted" in (tmp_path / "run" / "operator.log").read_text()
    assert summary["outcome"] == "completed" and summary["refused"] == [], summary["refused"]
    flight.assert_safe()


def test_frozen_agent_autopilot_holds_then_mission_resume(tmp_path: Path) -> None:
    held: list[tuple[float, ...]] = []

    def where_is_2(rehearsal: Rehearsal) -> None:
        held.append(tuple(rehearsal.fleet.position_enu(2, rehearsal.mission.origin)))

    async def probe(rehearsal: Rehearsal) -> None:
        where_is_2(rehearsal)

    frozen_for, resume_at = 3.0, FAULT_AT + 5.0
    actions = (
        Action(FAULT_AT + 1.5, probe, "where is 2"),  # past COM_OF_LOSS_T (1 s): held
        Action(FAULT_AT + frozen_for - 0.01, probe, "where is 2"),
        operator_command(resume_at, "resume", (2,)),
    )
    flight = RehearsedFlight(tmp_path / "run", fault_mission(3, "freeze"),
                             faults=(f"freeze:2@{FAULT_AT:g}+{frozen_for:g}",),
                             actions=actions)
    summary = flight.run()
    first, second = held
    assert math.dist(first[:2], second[:2]) < 1.0, held  # held, not drifting on a setpoint
    assert second[2] > 3.0, held
    (fault,) = summary["faults"]
    assert fault["at_end"]["2"]["vehicle_mode"] == "POSCTL"  # the autopilot's own hold
    thawed = flight.t0 + FAULT_AT + frozen_for
    stopped = flight.observer.first(2, lambda s: s.state in ("failsafe", "hold")
                                    and bool(s.last_error), thawed, "a failsafe with a reason")
    assert stopped.at - thawed < 1.0, stopped
    # It never took the vehicle back by itself between the thaw and the resume.
    between = flight.observer.since(2, thawed, flight.t0 + resume_at)
    assert all(s.status.state != "swarm" for s in between[1:]), between
    log = flight.ground_log()
    assert "agent 2 in failsafe" in log or "agent 2 (hold)" in log, log
    (answered,) = flight.rehearsal.operator.answers
    assert answered.answer.lines == ("agent 2: resume accepted",), answered
    again = _swarming_in_offboard(flight, 2, flight.t0 + resume_at)
    assert again - (flight.t0 + resume_at) < 5.0
    assert summary["outcome"] == "completed", summary["outcome"]
    flight.assert_safe()
