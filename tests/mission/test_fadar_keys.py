"""`observation.fadar`: the shared positions' rate, the simulator's network model, compensation."""

from __future__ import annotations

from pathlib import Path

import pytest

from visswarm_fly.mission.loader import MissionError, load_mission
from visswarm_fly.mission.schema import FadarConfig

MINIMAL = """\
swarm:
  agents: 4
  start:
    grid: {shape: [2, 2, 1], spacing: 6.0}
"""


def load(tmp_path: Path, text: str, name: str = "m.yaml"):  # type: ignore[no-untyped-def]
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return load_mission(path)


def error_of(tmp_path: Path, text: str) -> str:
    with pytest.raises(MissionError) as info:
        load(tmp_path, text)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{tmp_path / 'm.yaml'}: ")
    return message


def test_defaults_are_the_ideal_shared_positions(tmp_path: Path) -> None:
    mission = load(tmp_path, MINIMAL)
    assert mission.fadar == FadarConfig(10.0, 0.0, 0.0, 0.0, True, 0.5, "velocity")
    assert mission.fadar.ideal and not mission.fadar.second_order


def test_every_key_is_read(tmp_path: Path) -> None:
    text = MINIMAL + (
        "observation:\n  noise_std: 0.1\n  fadar: {rate: 25, delay: 0.25, jitter: 0.05,"
        " loss: 0.1, compensate: off, horizon: 0.8, extrapolate: acceleration}\n"
    )
    mission = load(tmp_path, text)
    assert mission.fadar == FadarConfig(25.0, 0.25, 0.05, 0.1, False, 0.8, "acceleration")
    assert mission.fadar.second_order
    assert not mission.fadar.ideal
    assert mission.observation.noise_std == 0.1  # the rest of observation is still read


@pytest.mark.parametrize(
    ("fadar", "problem"),
    [
        ("{rate: 0.5}", "observation.fadar.rate: must be >= 1, got 0.5"),
        ("{rate: 31}", "observation.fadar.rate: must be <= 30, got 31"),
        ("{delay: -0.1}", "observation.fadar.delay: must be >= 0, got -0.1"),
        ("{loss: 1.0}", "observation.fadar.loss: must be <= 0.99, got 1"),
        ("{horizon: 0}", "observation.fadar.horizon: must be > 0, got 0"),
        ("{compensate: 2}", "observation.fadar.compensate: must be on/off"),
        ("{extrapolate: jerk}",
         "observation.fadar.extrapolate: must be one of velocity, acceleration, got 'jerk'"),
        ("{lag: 0.1}", "observation.fadar.lag: unknown key"),
        ("[1, 2]", "observation.fadar: must be a mapping"),
    ],
)
def test_bad_values_are_one_line_errors(tmp_path: Path, fadar: str, problem: str) -> None:
    assert problem in error_of(tmp_path, MINIMAL + f"observation:\n  fadar: {fadar}\n")


def test_a_group_cannot_set_it(tmp_path: Path) -> None:
    text = MINIMAL + "groups:\n  - agents: [1]\n    observation: {fadar: {rate: 20}}\n"
    assert "groups[0].observation.fadar: is set for the whole swarm only" in error_of(
        tmp_path, text
    )


def test_settings_hash_sees_the_flight_settings_only(tmp_path: Path) -> None:
    plain = load(tmp_path, MINIMAL, "a.yaml").settings_hash(1)
    explicit = MINIMAL + (
        "observation:\n  fadar: {rate: 10, compensate: on, horizon: 0.5,"
        " extrapolate: velocity}\n"
    )
    assert load(tmp_path, explicit, "b.yaml").settings_hash(1) == plain  # the defaults
    changed = ("{rate: 20}", "{compensate: off}", "{horizon: 0.3}", "{extrapolate: acceleration}")
    for flight in changed:
        text = MINIMAL + f"observation:\n  fadar: {flight}\n"
        assert load(tmp_path, text, "c.yaml").settings_hash(1) != plain, flight
    # The network model is the simulator's: an agent flies the same with or without it.
    sim_only = MINIMAL + "observation:\n  fadar: {delay: 0.3, jitter: 0.1, loss: 0.2}\n"
    assert load(tmp_path, sim_only, "d.yaml").settings_hash(1) == plain
