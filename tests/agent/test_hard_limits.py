# Over 400 lines: the hard limits' cases share one rehearsal set-up and its helpers.
"""The agent's own hard limits: a horizontal radius and an
altitude ceiling about the mission origin from its own command line (`--max-radius`,
`--max-altitude`; 1000 m and 120 m unless given), which no mission and no command widens.

On virtual time with the shipped code (tests/rehearsal/swarm.py): a target or goto 100 km
away is refused with its reason; a mission handed out without a geofence to a secured
agent is refused (it stays waiting and says why); a hand-out reaching beyond the agent's
limits is refused, before and after a first mission; an agent flown or pushed beyond its
hard radius holds. Then the command line, the pure decisions, and the bundled missions
(each has a geofence within the default limits: a secured agent takes it).
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.agent.harness import log_events, swarm_on, take_off, write_mission
from tests.agent.test_mission_hand_out import SignedGround
from tests.rehearsal.swarm import SWARM, VirtualGround, VirtualSwarm
from visswarm_fly.agent.options import AgentOptions
from visswarm_fly.decisions.safety import (
    Reaction,
    airborne_verdict,
    hard_limit_verdict,
    resume_blocker,
    takeoff_limit_blocker,
)
from visswarm_fly.fadar.messages import Status
from visswarm_fly.mission.loader import load_mission
from visswarm_fly.mission.physical import NO_GEOFENCE, HardLimits, mission_refusal, point_refusal
from visswarm_fly.mission.schema import BoxFence, CylinderFence, FlightConfig, Mission
from visswarm_fly.rehearsal.model_vehicle import PHYSICS_HZ, TELEMETRY_HZ
from visswarm_fly.security.node import load_node
from visswarm_fly.security.signed_codec import SignedCodec
from visswarm_fly.sitl import FlightMode

pytestmark = pytest.mark.timeout(120)

STATUS = 1.0 / AgentOptions.status_hz  # s, 0.5
TICK = 1.0 / AgentOptions.control_hz  # s
ID_CHECK = 1.5  # s: the start's look for another holder of its id
HAND_OUT = 1.0  # s: the ground station re-sends the hand-out at 1 Hz
REPO = Path(__file__).resolve().parents[2]
FENCE = {"min": [-100.0, -100.0, -1.0], "max": [100.0, 100.0, 50.0]}  # within 1000 m / 120 m


def _refused(s: Status, kind: str) -> str:
    assert s.ack is not None and s.ack.kind == kind and not s.ack.accepted, s.ack
    return s.ack.reason


def _edit(path: Path, out: Path, change: dict[str, Any]) -> Path:
    """`path`'s mission with the top-level sections in `change` merged in, as `out`."""
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    for key, value in change.items():
        data[key] = {**data[key], **value} if isinstance(value, dict) else value
    out.write_text(yaml.safe_dump(data), encoding="utf-8")
    return out


def _handing_out(ground: VirtualGround, text: str) -> None:
    """The hand-out re-sent at 1 Hz, as the ground station does."""

    async def again() -> None:
        while True:
            ground.hand_out(text)
            await asyncio.sleep(HAND_OUT)

    ground.loop.create_task(again(), name="hand-out")


def _mission_ack(ground: VirtualGround, what: str) -> Status:
    return ground.wait_for(1, lambda s: s.ack is not None and s.ack.kind == "mission",
                           ID_CHECK + HAND_OUT + STATUS, what)


# --------------------------------------------------------------------------- commands


def test_a_target_or_goto_100_km_away_is_refused_with_its_reason(tmp_path: Path) -> None:
    # No geofence (an --insecure agent takes that): only the agent's own limits bound it.
    mission = write_mission(tmp_path / "m.yaml", 1)
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        ground = swarm.ground
        take_off(ground, 1)
        reason = _refused(ground.command(1, "goto", position=(100_000.0, 0.0, 5.0)), "goto")
        assert reason.startswith("goto refused: [100000, 0, 5] is 100000 m from the mission "
                                 "origin"), reason
        assert "radius 1000 m (--max-radius)" in reason
        swarm_on(ground, 1)
        s = ground.command(1, "target", position=(0.0, -100_000.0, 5.0))
        assert "target refused" in _refused(s, "target") and "--max-radius" in s.ack.reason
        s = ground.command(1, "target", position=(0.0, 0.0, 500.0))
        assert "above this agent's ceiling 120 m (--max-altitude)" in _refused(s, "target")
        assert s.state == "swarm"  # refused, nothing else changed
        accepted = ground.command(1, "target", position=(0.0, 20.0, 5.0))
        assert accepted.ack is not None and accepted.ack.accepted


# --------------------------------------------------------------------------- hand-outs


def test_a_mission_without_a_geofence_is_refused_by_a_secured_agent(
    tmp_path: Path, swarm_keys: Path
) -> None:
    bare = write_mission(tmp_path / "bare.yaml", 1)
    fenced = write_mission(tmp_path / "fenced.yaml", 1, flight={"geofence": FENCE})
    with VirtualSwarm(None, 1, tmp_path, agents=(), heartbeat=False, origin_of=bare) as swarm:
        ground = SignedGround(swarm, SignedCodec(load_node(swarm_keys, "ground", SWARM)))
        node = swarm.start_agent(1, None)  # not run yet: it gets its key first (--keys)
        node.agent.options = dataclasses.replace(
            node.agent.options, codec=SignedCodec(load_node(swarm_keys, "agent-1", SWARM)))
        _handing_out(ground, bare.read_text())
        s = _mission_ack(ground, "the hand-out refused")
        assert "no geofence (flight.geofence)" in _refused(s, "mission")
        assert "--allow-no-geofence" in s.ack.reason
        swarm.run_for(2 * HAND_OUT)  # it stays waiting: idle, no mission, no autopilot link
        s = ground.status(1)
        assert s is not None and s.state == "idle" and s.reason == "no mission"
        assert not s.settings_hash and swarm.agents[1].vehicle is None
        # The same mission with a geofence is taken.
        expected = load_mission(fenced).settings_hash(1)
        _handing_out(ground, fenced.read_text())
        ground.wait_for(1, lambda s: s.settings_hash == expected, HAND_OUT + STATUS,
                        "the fenced mission taken")


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"swarm": {"start": {"positions": [[2000.0, 0.0, 5.0]]}}},
         "swarm.start: agent 1 starts at [2000, 0, 5], 2000 m from the mission origin"),
        ({"flight": {"geofence": {"radius": 1500.0, "ceiling": 50.0}}},
         "flight.geofence: reaches 1500 m from the mission origin"),
        ({"flight": {"geofence": {"min": [-10.0, -10.0, -1.0], "max": [10.0, 10.0, 300.0]}}},
         "flight.geofence: reaches 300 m up"),
        ({"steps": [{"at": 0.0, "name": "far", "target": {"agents": "all",
                                                            "position": [0.0, 3000.0, 5.0]}}]},
         "steps[0] (far): target [0, 3000, 5] is 3000 m from the mission origin"),
    ],
    ids=["start", "fence-radius", "fence-ceiling", "step"],
)
def test_a_hand_out_beyond_the_agents_limits_is_refused(
    tmp_path: Path, change: dict[str, Any], words: str
) -> None:
    base = write_mission(tmp_path / "base.yaml", 1)
    far = _edit(base, tmp_path / "far.yaml", change)
    with VirtualSwarm(None, 1, tmp_path, origin_of=base) as swarm:  # --insecure, waiting
        ground = swarm.ground
        _handing_out(ground, far.read_text())
        s = _mission_ack(ground, "the hand-out refused")
        assert words in _refused(s, "mission"), s.ack
        assert s.ack.reason.startswith("bad mission: ")
        swarm.run_for(2 * HAND_OUT)
        s = ground.status(1)
        assert s is not None and s.state == "idle" and s.reason == "no mission"
        assert not s.settings_hash and swarm.agents[1].vehicle is None


def test_a_later_hand_out_beyond_the_agents_radius_is_refused(tmp_path: Path) -> None:
    first = write_mission(tmp_path / "m.yaml", 1)
    far = _edit(first, tmp_path / "far.yaml",
                {"swarm": {"start": {"positions": [[0.0, 1200.0, 5.0]]}}})
    expected = load_mission(first).settings_hash(1)
    with VirtualSwarm(first, 1, tmp_path) as swarm:  # flies `first` (--mission)
        ground = swarm.ground
        ground.wait_for(1, lambda s: s.settings_hash == expected, 10.0, "first mission")
        ground.hand_out(far.read_text())
        s = ground.wait_for(1, lambda s: s.ack is not None and s.ack.kind == "mission",
                            1.0, "the hand-out refused")
        assert "1200 m from the mission origin" in _refused(s, "mission")
        swarm.run_for(STATUS)
        s = ground.status(1)
        assert s is not None and s.settings_hash == expected  # still the first mission


# --------------------------------------------------------------------------- in flight


def test_an_agent_pushed_beyond_its_hard_radius_holds(tmp_path: Path) -> None:
    mission = write_mission(tmp_path / "m.yaml", 1)  # no geofence: the hard limits alone
    with VirtualSwarm(mission, 1, tmp_path) as swarm:
        ground = swarm.ground
        take_off(ground, 1)
        swarm_on(ground, 1)
        # A gust (the test) puts it 1100 m north of the origin, 5 m up (NED about home).
        swarm.model(1).set_state((1100.0, 0.0, -5.0))
        s = ground.wait_for(1, lambda s: s.state == "hold", 1.0 / TELEMETRY_HZ + TICK + STATUS,
                            "hard-limit hold")
        assert "beyond this agent's hard limits" in s.last_error, s.last_error
        assert "radius 1000 m (--max-radius)" in s.last_error
        resumed = ground.command(1, "resume")
        assert "beyond this agent's hard limits" in _refused(resumed, "resume")


def test_an_agent_flown_beyond_its_own_radius_holds(tmp_path: Path) -> None:
    # No geofence (--insecure): the agent's own radius, 15 m here, is the fence it flies.
    # (A mission fence wider than the limits is refused: test_a_hand_out_beyond_...)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with VirtualSwarm(mission, 1, tmp_path, agents=()) as swarm:
        node = swarm.start_agent(1, mission)  # not run yet: its command line first
        node.agent.options = dataclasses.replace(node.agent.options,
                                                 limits=HardLimits(radius=15.0, ceiling=30.0))
        ground = swarm.ground
        take_off(ground, 1)
        swarm_on(ground, 1)
        s = ground.command(1, "target", position=(0.0, 50.0, 5.0))
        assert "beyond this agent's hard radius 15 m" in _refused(s, "target")
        ground.command(1, "direction", direction=(0.0, 1.0, 0.0))  # north, out of the radius
        swarm.run_until(lambda: math.hypot(*swarm.position_enu(1)[:2]) > 15.0, 30.0,
                        "beyond 15 m")
        # the autopilot holds within a telemetry sample, a control tick and a physics step
        swarm.run_until(lambda: swarm.model(1).mode is FlightMode.LOITER,
                        1.0 / TELEMETRY_HZ + TICK + 1.0 / PHYSICS_HZ, "autopilot hold")
        s = ground.wait_for(1, lambda s: s.state == "hold", STATUS + TICK, "hard-limit hold")
        assert "beyond this agent's hard limits" in s.last_error
        swarm.run_for(2.0)
        assert 15.0 < swarm.position_enu(1)[1] < 20.0  # held at its own radius
        assert math.hypot(*swarm.model(1).body.velocity) < 0.5


def test_allow_no_geofence_takes_the_mission_and_says_so(tmp_path: Path, swarm_keys: Path) -> None:
    bare = write_mission(tmp_path / "bare.yaml", 1)
    expected = load_mission(bare).settings_hash(1)
    with VirtualSwarm(None, 1, tmp_path, agents=(), heartbeat=False, origin_of=bare) as swarm:
        ground = SignedGround(swarm, SignedCodec(load_node(swarm_keys, "ground", SWARM)))
        node = swarm.start_agent(1, None)
        node.agent.options = dataclasses.replace(
            node.agent.options, codec=SignedCodec(load_node(swarm_keys, "agent-1", SWARM)),
            allow_no_geofence=True)
        _handing_out(ground, bare.read_text())
        ground.wait_for(1, lambda s: s.settings_hash == expected, ID_CHECK + HAND_OUT + STATUS,
                        "the mission taken")
        warnings = log_events(tmp_path, 1, "warning")
        assert len(warnings) == 1 and "--allow-no-geofence" in warnings[0]["reason"]


# --------------------------------------------------------------------------- the command line


@pytest.mark.parametrize("value", ["0", "-5", "nan", "inf", "ten"])
@pytest.mark.parametrize("option", ["--max-radius", "--max-altitude"])
def test_a_limit_that_is_not_a_positive_finite_number_is_refused_in_one_line(
    option: str, value: str
) -> None:
    done = _cli("agent", "--id", "1", "--connect", "udpin://127.0.0.1:1", "--insecure",
                option, value)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and option in done.stderr, done.stderr


def test_a_mission_file_beyond_the_hard_limits_is_refused_at_start(tmp_path: Path) -> None:
    done = _cli("agent", "--id", "1", "--connect", "udpin://127.0.0.1:1", "--insecure",
                "--max-altitude", "20", "--mission", str(REPO / "mission" / "demo.yaml"))
    assert done.returncode == 2
    line = done.stderr.strip().splitlines()[-1]  # after the --insecure warning
    assert line.endswith("demo.yaml: flight.geofence: reaches 25 m up, above this agent's "
                         "ceiling 20 m (--max-altitude)"), done.stderr


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "visswarm_fly.cli", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=60)


# --------------------------------------------------------------------------- pure decisions

LIMITS = HardLimits(radius=1000.0, ceiling=120.0)


@pytest.mark.parametrize(
    ("point", "problem"),
    [
        ((0.0, 0.0, 0.0), ""),
        ((600.0, 800.0, 120.0), ""),  # on the radius and at the ceiling: inside
        ((600.0, 800.1, 10.0), "[600, 800.1, 10] is 1000 m from the mission origin, beyond "
                               "this agent's hard radius 1000 m (--max-radius)"),
        ((0.0, 0.0, 120.5), "[0, 0, 120.5] is above this agent's ceiling 120 m "
                            "(--max-altitude)"),
        ((math.nan, 0.0, 10.0), "[nan, 0, 10] is nan m from the mission origin, beyond this "
                                "agent's hard radius 1000 m (--max-radius)"),
        ((0.0, 0.0, math.inf), "[0, 0, inf] is above this agent's ceiling 120 m "
                               "(--max-altitude)"),
    ],
)
def test_point_problem(point: tuple[float, float, float], problem: str) -> None:
    assert LIMITS.point_problem(point) == problem


@pytest.mark.parametrize(
    ("fence", "reaches"),
    [
        (BoxFence((-600.0, -800.0, -1.0), (10.0, 10.0, 120.0)), ""),
        (BoxFence((-10.0, -10.0, -1.0), (600.1, 800.0, 50.0)), "reaches 1000 m"),
        (BoxFence((-10.0, -10.0, -1.0), (10.0, 10.0, 121.0)), "reaches 121 m up"),
        (CylinderFence(center=(300.0, 400.0), radius=500.0, ceiling=100.0), ""),
        (CylinderFence(center=(300.0, 400.0), radius=501.0, ceiling=100.0), "reaches 1001 m"),
        (CylinderFence(center=(0.0, 0.0), radius=50.0, ceiling=150.0), "reaches 150 m up"),
    ],
)
def test_fence_problem(fence: BoxFence | CylinderFence, reaches: str) -> None:
    problem = LIMITS.fence_problem(fence)
    assert problem.startswith(reaches) and bool(problem) == bool(reaches), problem


def _mission(tmp_path: Path, **change: Any) -> Mission:
    base = write_mission(tmp_path / "base.yaml", 2, flight={"geofence": FENCE})
    return load_mission(_edit(base, tmp_path / "m.yaml", change))


def test_mission_refusal(tmp_path: Path) -> None:
    fenced = _mission(tmp_path)
    assert mission_refusal(fenced, 1, LIMITS, need_geofence=True) == ""
    bare = _mission(tmp_path, flight={"geofence": None})
    assert mission_refusal(bare, 1, LIMITS, need_geofence=False) == ""
    assert mission_refusal(bare, 1, LIMITS, need_geofence=True) == f"{bare.source}: {NO_GEOFENCE}"
    # Only what reaches this agent counts: agent 2's far start is agent 2's to refuse.
    far = _mission(tmp_path, flight={"geofence": None},
                   swarm={"start": {"positions": [[0.0, 0.0, 5.0], [0.0, 5000.0, 5.0]]}})
    assert mission_refusal(far, 1, LIMITS, False) == ""
    assert "swarm.start: agent 2 starts at [0, 5000, 5], 5000 m" in mission_refusal(
        far, 2, LIMITS, False)
    steps = [{"at": 0.0, "target": {"agents": [2], "position": [0.0, 0.0, 500.0]}},
             {"at": 1.0, "name": "up", "takeoff": {"agents": [1], "altitude": 130.0}}]
    stepped = _mission(tmp_path, steps=steps)
    assert mission_refusal(stepped, 1, LIMITS, True) == (
        f"{stepped.source}: steps[1] (up): takeoff to 130 m is above this agent's ceiling 120 m "
        "(--max-altitude)")
    assert mission_refusal(stepped, 2, LIMITS, True).endswith(
        "steps[0]: target [0, 0, 500] is above this agent's ceiling 120 m (--max-altitude)")
    high = _mission(tmp_path, flight={"takeoff_altitude": 70.0})
    assert "flight.takeoff_altitude: 70 m is above this agent's ceiling 60 m" in (
        mission_refusal(high, 1, HardLimits(ceiling=60.0), False))
    assert mission_refusal(fenced, 1, HardLimits(radius=100.0), False).endswith(
        "flight.geofence: reaches 141 m from the mission origin, beyond this agent's hard "
        "radius 100 m (--max-radius)")


def test_point_refusal_checks_the_agents_limits_first(tmp_path: Path) -> None:
    fenced = _mission(tmp_path)
    far = (0.0, 2000.0, 5.0)  # outside the fence and beyond the radius
    assert point_refusal(fenced, "goto", far, 1).endswith("outside the geofence (flight.geofence)")
    assert "beyond this agent's hard radius" in point_refusal(fenced, "goto", far, 1, LIMITS)
    assert point_refusal(fenced, "goto", (0.0, 20.0, 5.0), 1, LIMITS) == ""


FLIGHT = FlightConfig(geofence=BoxFence((-100.0, -100.0, -1.0), (100.0, 100.0, 50.0)))
NARROW = HardLimits(radius=15.0, ceiling=30.0)


@pytest.mark.parametrize(
    ("position", "limits", "beyond", "reason"),
    [
        ((10.0, 0.0, 5.0), NARROW, False, ""),
        ((0.0, 20.0, 5.0), NARROW, True, "beyond this agent's hard limits: [0, 20, 5] is 20 m"),
        ((0.0, 0.0, 40.0), NARROW, True, "beyond this agent's hard limits: [0, 0, 40] is above"),
        ((0.0, 200.0, 5.0), NARROW, True, "outside geofence"),  # both: the mission's first
        ((0.0, 150.0, 5.0), LIMITS, False, "outside geofence"),
    ],
)
def test_the_fence_flown_is_the_narrower(
    position: tuple[float, float, float], limits: HardLimits, beyond: bool, reason: str
) -> None:
    v = airborne_verdict(100.0, True, 100.0, 100.0, position, FLIGHT, limits)
    assert v.reason.startswith(reason) and (v.reaction is Reaction.HOLD) == bool(reason)
    hard = hard_limit_verdict(position, limits)
    assert (hard.reaction is Reaction.HOLD) == beyond and hard.reason.startswith(
        "beyond this agent's hard limits: " if beyond else "")
    blocked = resume_blocker(100.0, True, True, 100.0, position, 100.0, FLIGHT, limits)
    assert blocked.startswith(reason) and bool(blocked) == bool(reason)
    # not commanding (hold, failsafe): the autopilot holds already, nothing more to do
    assert airborne_verdict(100.0, False, 100.0, 100.0, position, FLIGHT, limits).reaction \
        is Reaction.OK


def test_no_geofence_still_has_the_hard_one() -> None:
    bare = FlightConfig()
    v = airborne_verdict(100.0, True, 100.0, 100.0, (0.0, 1100.0, 5.0), bare)  # the defaults
    assert v.reaction is Reaction.HOLD and "hard radius 1000 m" in v.reason


@pytest.mark.parametrize(
    ("position", "altitude", "refusal"),
    [
        ((0.0, 0.0, 0.0), 10.0, ""),
        (None, 10.0, ""),
        ((0.0, 0.0, 0.0), 31.0, "takeoff refused: climbing to [0, 0, 31] is above this "
                                "agent's ceiling 30 m (--max-altitude)"),
        (None, 31.0, "takeoff refused: climbing to [0, 0, 31] is above"),
        ((0.0, 16.0, 0.0), 5.0, "takeoff refused: climbing to [0, 16, 5] is 16 m from"),
    ],
)
def test_takeoff_limit_blocker(
    position: tuple[float, float, float] | None, altitude: float, refusal: str
) -> None:
    blocked = takeoff_limit_blocker(position, altitude, NARROW)
    assert blocked.startswith(refusal) and bool(blocked) == bool(refusal)


@pytest.mark.parametrize("path", sorted((REPO / "mission").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_bundled_mission_is_taken_by_a_secured_agent_with_the_default_limits(
    path: Path,
) -> None:
    mission = load_mission(path)
    assert mission.flight.geofence is not None
    for agent_id in mission.agent_ids:
        assert mission_refusal(mission, agent_id, HardLimits(), need_geofence=True) == ""
