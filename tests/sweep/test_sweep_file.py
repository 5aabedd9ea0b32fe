"""The sweep file and its plan: one-line refusals (exit 2), seeds, run names, bundled studies."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.invoke import assert_refused, invoke
from tests.sweep.tiny import write_tiny
from visswarm_fly.errors import InputError
from visswarm_fly.mission.bundled import bundled_dir
from visswarm_fly.sweep.plan import OverrideError, plan_runs, read_base, set_dotted
from visswarm_fly.sweep.spec import derive_seeds, load_sweep

HEAD = "mission: base.yaml\n"
ONE = HEAD + "vary: {controller.s_att: [1.0]}\n"

BAD = {
    "unknown mission key": (HEAD + "vary: {controller.s_attt: [1.0]}", "vary.controller.s_attt:"),
    "unknown section": (HEAD + "vary: {nosuch.key: [1]}", "vary.nosuch.key:"),
    "into a number": (HEAD + "vary: {controller.s_att.x: [1]}", "vary.controller.s_att.x:"),
    "bad value": (HEAD + "vary: {controller.s_att: [1.0, -2.0]}", "vary.controller.s_att:"),
    "empty list": (HEAD + "vary: {controller.s_att: []}", "vary.controller.s_att: no values"),
    "empty grid": (HEAD + "vary: {}", "vary:"),
    "no vary": (HEAD, "vary:"),
    "range without steps": (
        HEAD + "vary: {controller.s_att: {from: 1, to: 2}}", "vary.controller.s_att.steps:"
    ),
    "bad draws": (
        HEAD + "vary: {controller.s_att: {uniform: [2, 1], count: 3}}",
        "vary.controller.s_att.uniform:",
    ),
    "bad agents": (HEAD + "vary: {swarm.agents: [0]}", "vary.swarm.agents:"),
    "list index": (HEAD + "vary: {steps.5.at: [1.0]}", "vary.steps.5.at:"),
    "bad set": (ONE + "set: {sim.durations: 3}", "set.sim.durations:"),
    "set and vary": (ONE + "set: {controller.s_att: 2.0}", "set.controller.s_att:"),
    "no seeds": (HEAD + "vary: {controller.s_att: [1.0]}\nseeds: {count: 0}", "seeds.count:"),
    "unknown figure": (HEAD + "vary: {controller.s_att: [1.0]}\ncollect: [speedz]", "collect:"),
    "unknown top key": (HEAD + "vary: {controller.s_att: [1.0]}\nvaries: {}", "varies:"),
    "no base": ("mission: nosuch.yaml\nvary: {controller.s_att: [1.0]}", "mission:"),
    "not yaml": (HEAD + "vary: [", "line"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_sweep_file_is_refused_with_one_line(case: str, tmp_path: Path) -> None:
    text, where = BAD[case]
    path = write_tiny(tmp_path, text)
    argv = ["sweep", str(path), "--plan", "--out", str(tmp_path / "out")]
    line = assert_refused(invoke(argv), argv)
    assert line.startswith(f"visswarm-fly sweep: {path}: {where}"), line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--engine", "ray"], "--engine ray: not supported"),
        (["--address", "tcp://127.0.0.1:1"], "--address: only for --engine dask"),
        (["--duration", "0"], "--duration"),
    ],
)
def test_bad_options_are_refused_with_one_line(argv: list[str], says: str, tmp_path: Path) -> None:
    full = ["sweep", str(write_tiny(tmp_path)), "--out", str(tmp_path / "out"), *argv]
    assert says in assert_refused(invoke(full), full)


def test_without_dask_the_dask_engine_says_which_extra_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` fails
    argv = ["sweep", str(write_tiny(tmp_path)), "--engine", "dask", "--out", str(tmp_path / "o")]
    line = assert_refused(invoke(argv), argv)
    assert "pip install 'visswarm-fly[dask]'" in line
    assert not (tmp_path / "o").exists()  # refused before anything ran


def test_seeds_are_derived_reproducibly_from_the_root() -> None:
    assert derive_seeds(7, 3) == derive_seeds(7, 3)
    assert derive_seeds(7, 5)[:3] == derive_seeds(7, 3)  # more seeds keep the first ones
    assert derive_seeds(8, 3) != derive_seeds(7, 3)
    assert len(set(derive_seeds(7, 100))) == 100


def test_runs_are_the_grid_times_the_seeds_named_by_their_settings(tmp_path: Path) -> None:
    path = write_tiny(tmp_path)
    spec = load_sweep(path)
    runs = plan_runs(spec, read_base(spec))
    assert len(runs) == 8
    assert [r.settings for r in runs[::2]] == [
        (("controller.s_att", a), ("observation.range", b)) for a in (1.0, 8.0) for b in (7.0, 30.0)
    ]
    assert len({r.run_id for r in runs}) == 8
    assert [r.run_id for r in plan_runs(spec, read_base(spec))] == [r.run_id for r in runs]
    assert runs[0].data["controller"]["s_att"] == 1.0
    assert runs[0].data["sim"]["seed"] == runs[0].seed
    # a changed fixed override is another run (no stale resume)
    other = load_sweep(write_tiny(tmp_path / "b", (tmp_path / "sweep.yaml").read_text()
                                  + "set: {sim.duration: 3.0}\n"))
    assert not {r.run_id for r in plan_runs(other, read_base(other))} & {r.run_id for r in runs}


def test_value_forms_lists_ranges_and_seeded_draws(tmp_path: Path) -> None:
    text = HEAD + (
        "vary:\n  swarm.agents: {from: 2, to: 8, steps: 4}\n"
        "  controller.s_att: {from: 1.0, to: 2.0, steps: 3}\n"
        "  controller.drag: {uniform: [0.0, 0.1], count: 2, seed: 5}\n"
    )
    spec = load_sweep(write_tiny(tmp_path, text))
    values = dict(spec.vary)
    assert values["swarm.agents"] == (2, 4, 6, 8)
    assert values["controller.s_att"] == (1.0, 1.5, 2.0)
    drags = values["controller.drag"]
    assert len(drags) == 2 and all(0.0 <= d <= 0.1 for d in drags)
    assert load_sweep(write_tiny(tmp_path / "again", text)).vary == spec.vary


def test_dotted_keys_write_into_the_raw_mapping() -> None:
    data: dict[str, object] = {"a": {"b": 1}, "steps": [{"at": 0.0}]}
    set_dotted(data, "a.c.d", 2)
    set_dotted(data, "steps.0.at", 5.0)
    assert data == {"a": {"b": 1, "c": {"d": 2}}, "steps": [{"at": 5.0}]}
    with pytest.raises(OverrideError):
        set_dotted(data, "a.b.x", 3)
    with pytest.raises(OverrideError):
        set_dotted(data, "steps.1.at", 3)


def _bundled_sweeps() -> list[Path]:
    folder = bundled_dir()
    assert folder is not None
    return sorted((folder / "sweeps").glob("*.yaml"))


def test_the_bundled_studies_are_there() -> None:
    assert {p.stem for p in _bundled_sweeps()} == {"range-limit", "swarm-size", "drag-lag"}


@pytest.mark.parametrize("path", _bundled_sweeps(), ids=lambda p: p.stem)
def test_a_bundled_study_plans(path: Path, tmp_path: Path) -> None:
    """Every bundled study validates (each setting through the mission loader) and has
    the size its study calls for."""
    expected = {"range-limit": 120, "swarm-size": 50, "drag-lag": 100}[path.stem]
    argv = ["sweep", path.stem, "--plan", "--out", str(tmp_path / "out")]
    outcome = invoke(argv)
    assert outcome.code == 0, outcome.err
    assert f"= {expected} runs ({expected} to run, 0 already done)" in outcome.out
    spec = load_sweep(path)
    if path.stem == "range-limit":
        assert len(spec.seeds) >= 10
    if path.stem == "swarm-size":
        assert dict(spec.vary)["swarm.agents"] == (25, 50, 100, 200, 400)
        assert None in dict(spec.vary)["observation.range"]


def test_a_bundled_name_that_is_not_there_is_refused(tmp_path: Path) -> None:
    argv = ["sweep", "nosuch-study", "--plan"]
    line = assert_refused(invoke(argv), argv)
    assert "range-limit" in line  # names the bundled ones


def test_load_sweep_raises_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError):
        load_sweep(write_tiny(tmp_path, HEAD + "vary: {x: 1}"))
