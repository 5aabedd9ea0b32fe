"""A step of the autopilot's time is reported, not silently everything-stale.

When the autopilot's GNSS time jumps (or the measured offset goes past
`flight.max_clock_offset`), the agent says so in its status `last_error` and its log, with the
size of the step: the `stale` drops that follow are explained, and the ground station's table
shows the agent's clock problem. On virtual time, the shipped code (tests/rehearsal/swarm.py):
the vehicle model's SYSTEM_TIME (`ModelVehicle._system_time`) of one agent jumps.
"""

from __future__ import annotations

import json
from pathlib import Path

from tests.agent.harness import write_mission
from tests.rehearsal.swarm import VirtualSwarm
from visswarm_fly.agent.clock import ClockEstimate, ClockWatch
from visswarm_fly.ground.status_table import agent_row
from visswarm_fly.mission.schema import Mission
from visswarm_fly.rehearsal.model_vehicle import FleetModel, ModelVehicle

BOUND = 0.25  # s: flight.max_clock_offset, the shipped default


def _stepping(swarm: VirtualSwarm, agent_id: int, step: list[float]) -> None:
    """Vehicle `agent_id`'s autopilot sends SYSTEM_TIME `step[0]` s off the world's time (a
    GNSS receiver whose time jumps); the other vehicles' times stay true."""
    fleet = swarm.fleet

    def vehicle(sysid: int, mission: Mission) -> ModelVehicle:
        link = FleetModel.vehicle(fleet, sysid, mission)
        if sysid == agent_id:

            def system_time() -> None:
                if link.link_up and link.on_unix_time is not None:
                    link.on_unix_time(int((link.clock.time() + step[0]) * 1e6))

            link._system_time = system_time  # type: ignore[method-assign]  # before connect()
        return link

    fleet.vehicle = vehicle  # type: ignore[method-assign]


def _clock_events(log_dir: Path, agent_id: int) -> list[dict[str, object]]:
    events = []
    for path in log_dir.glob(f"agent-{agent_id}-*.jsonl"):
        for line in path.read_text(encoding="utf-8").splitlines():
            event = json.loads(line)
            if event["event"] == "clock":
                events.append(event)
    return events


def test_a_forward_step_is_reported_and_explains_the_stale_drops(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 2)
    step = [0.0]
    with VirtualSwarm(mission, 2, tmp_path) as swarm:
        _stepping(swarm, 2, step)  # before the agents connect (the world has not run)
        ground = swarm.ground
        s = ground.wait_for(2, lambda s: s.clock_offset is not None and 1 in s.neighbours,
                            30.0, "agent 2 with a clock, seeing agent 1")
        swarm.run_for(10.0)  # the estimate's first window (nothing is told before it)
        s = ground.status(2)
        assert s is not None and s.last_error == "" and not s.dropped
        step[0] = 10.0  # the autopilot's time jumps 10 s ahead
        s = ground.wait_for(2, lambda s: "clock" in s.last_error, 3.0, "the step reported")
        assert s.last_error.startswith("clock stepped +10.000 s"), s.last_error
        # Agent 2's clock follows its autopilot: agent 1's poses are 10 s old on it, and
        # dropped as stale (more than 5 s): the status says why.
        s = ground.wait_for(2, lambda s: s.dropped.get("pose.stale", 0) >= 5, 5.0,
                            "agent 1's poses dropped as stale")
        assert 1 not in s.neighbours
        assert s.last_error.startswith("clock stepped +10.000 s"), s.last_error
        row = agent_row(2, s, None, None)  # the ground station's table (`mission status`)
        assert "clock stepped +10.000 s" in row, row
        other = ground.status(1)
        assert other is not None and "clock" not in other.last_error  # agent 1's is fine
    events = _clock_events(tmp_path, 2)
    assert [round(float(e["step"]), 3) for e in events if "step" in e] == [10.0], events  # type: ignore[arg-type]
    assert not _clock_events(tmp_path, 1)


def test_a_backward_step_is_reported_as_uncertain_then_as_the_step(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1)
    step = [0.0]
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        _stepping(swarm, 1, step)
        ground = swarm.ground
        ground.wait_for(1, lambda s: s.clock_offset is not None, 30.0, "a clock offset")
        swarm.run_for(10.0)  # the estimate's first window
        step[0] = -4.0
        # The estimate is the largest offset of the last 10 samples (the least delayed): a
        # smaller sample may be a late one; once half the window says so, it is uncertain ...
        s = ground.wait_for(1, lambda s: "clock" in s.last_error, 8.0, "the clock in doubt")
        assert s.last_error.startswith("clock offset uncertain"), s.last_error
        # ... and once the window holds the new time only, the clock steps back: said so
        s = ground.wait_for(1, lambda s: s.last_error.startswith("clock stepped"), 15.0,
                            "the step reported")
        assert s.last_error.startswith("clock stepped -4.000 s"), s.last_error


# --------------------------------------------------------------------------- the pure part


def _e(offset: float | None, spread: float | None = 0.0, samples: int = 10) -> ClockEstimate:
    return ClockEstimate(offset, None if offset is None else spread, samples)


def test_the_watch_tells_each_step_and_each_new_problem_once() -> None:
    watch = ClockWatch()
    assert watch.update("autopilot", _e(None, samples=0), BOUND) is None  # no time yet
    # the first window: the estimate converges (a busy start delays samples): not told
    assert watch.update("autopilot", _e(1.5, spread=0.4, samples=3), BOUND) is None
    assert watch.update("autopilot", _e(2.0), BOUND) is None  # settled: no step, no problem
    assert watch.update("autopilot", _e(2.1), BOUND) is None  # within the bound
    news = watch.update("autopilot", _e(7.1), BOUND)
    assert news is not None and news.step is not None and abs(news.step - 5.0) < 1e-9
    assert news.text.startswith("clock stepped +5.000 s") and "stale" in news.text
    assert watch.update("autopilot", _e(7.1), BOUND) is None  # told once
    news = watch.update("autopilot", _e(7.1, spread=0.4), BOUND)
    assert news is not None and news.step is None
    assert news.text.startswith("clock offset uncertain: ±0.400 s")
    assert watch.update("autopilot", _e(7.1, spread=0.5), BOUND) is None  # the same problem
    news = watch.update("autopilot", _e(7.1), BOUND)
    assert news is not None and news.problem == "" and news.text == ""  # over: the log only


def test_the_watch_tells_a_host_clock_off_the_autopilots_time() -> None:
    watch = ClockWatch()
    assert watch.update("host", _e(0.01), BOUND) is None
    news = watch.update("host", _e(3.0), BOUND)  # the autopilot's time jumps 3 s ahead
    assert news is not None and news.step is not None
    assert news.text.startswith("clock stepped +2.990 s"), news.text
    assert "host clock +3.000 s off the autopilot's time" in news.text  # swarm on refused
    assert watch.update("host", _e(3.0), BOUND) is None
