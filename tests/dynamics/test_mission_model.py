"""The mission's `sim:` section selects the vehicle model the simulator flies."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from visswarm_fly.dynamics import ModelConfig, WindConfig
from visswarm_fly.mission.loader import MissionError, parse_mission
from visswarm_fly.mission.schema import Mission
from visswarm_fly.sim.runner import Simulation

# Four agents hovering in a square, no steps: the swarm holds its lattice.
BASE = {
    "swarm": {"agents": 4, "start": {"grid": {"shape": [2, 2, 1], "spacing": 6.0}}},
    "sim": {"duration": 4.0},
}


def mission(sim: dict[str, object] | None = None, **top: object) -> Mission:
    data = yaml.safe_load(yaml.safe_dump({**BASE, **top}))
    data["sim"].update(sim or {})
    return parse_mission(data, "m.yaml")


def test_defaults_are_the_spec_point_mass() -> None:
    sim = mission().sim
    assert (sim.lag, sim.wind, sim.ground_friction) == (0.0, None, False)
    assert sim.model() == ModelConfig()


def test_lag_wind_and_ground_are_read() -> None:
    wind = {"steady": [0.3, 0.0, 0.0], "gust_std": 0.2, "gust_tau": 1.5, "seed": 4}
    sim = mission({"lag": 0.1, "wind": wind, "ground_friction": True}).sim
    assert sim.model() == ModelConfig(
        lag=0.1, wind=WindConfig((0.3, 0.0, 0.0), 0.2, 1.5, 4), ground_friction=True
    )
    assert mission({"wind": {}}).sim.wind == WindConfig()  # on, calm unless told
    assert mission({"wind": None}).sim.wind is None


def test_a_group_may_fly_another_model() -> None:
    m = mission(
        {"lag": 0.1},
        groups=[{"agents": [2], "sim": {"wind": {"steady": [0.0, 1.0, 0.0]}}}],
    )
    assert m.sim_for(1).model() == ModelConfig(lag=0.1)
    assert m.sim_for(2).model() == ModelConfig(lag=0.1, wind=WindConfig(steady=(0.0, 1.0, 0.0)))


@pytest.mark.parametrize(
    ("sim", "field", "problem"),
    [
        ({"lag": -0.1}, "sim.lag", "must be >= 0"),
        ({"lag": "slow"}, "sim.lag", "must be a number"),
        ({"wind": {"steady": [1.0, 2.0]}}, "sim.wind.steady", "list of 3 numbers"),
        ({"wind": {"gust_std": -1.0}}, "sim.wind.gust_std", "must be >= 0"),
        ({"wind": {"gust_tau": 0.0}}, "sim.wind.gust_tau", "must be > 0"),
        ({"wind": {"seed": 1.5}}, "sim.wind.seed", "whole number"),
        ({"wind": {"gusts": 1.0}}, "sim.wind.gusts", "unknown"),
        ({"wind": 3.0}, "sim.wind", "mapping"),
        ({"ground_friction": 2}, "sim.ground_friction", "on/off"),
    ],
)
def test_bad_model_keys_name_file_and_field(
    sim: dict[str, object], field: str, problem: str
) -> None:
    with pytest.raises(MissionError) as error:
        mission(sim)
    assert str(error.value).startswith(f"m.yaml: {field}: ")
    assert problem in str(error.value)


def _run(m: Mission, out: Path) -> np.ndarray:
    Simulation(m, out, plots=False).run()
    return np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)


def test_the_simulator_flies_what_the_mission_selects(tmp_path: Path) -> None:
    plain = _run(mission(), tmp_path / "plain")
    explicit = _run(
        mission({"lag": 0.0, "wind": None, "ground_friction": False}), tmp_path / "explicit"
    )
    np.testing.assert_array_equal(plain, explicit)  # the defaults are the point mass
    lagged = _run(mission({"lag": 0.3}), tmp_path / "lagged")
    windy = _run(mission({"wind": {"steady": [0.5, 0.0, 0.0]}}), tmp_path / "windy")
    assert not np.array_equal(plain, lagged)
    x = 2  # trajectory.csv: t, id, x, y, z, ...
    assert windy[-4:, x].mean() > plain[-4:, x].mean() + 0.5  # blown east
