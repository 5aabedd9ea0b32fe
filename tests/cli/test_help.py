"""Every subcommand's --help works (exit 0, text on stdout, nothing on stderr)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.invoke import invoke
from visswarm_fly.cli import COMMANDS
from visswarm_fly.station_command import ONE_SHOT

HELPS = [
    [],
    *[[name] for name in COMMANDS],
    *[["mission", action] for action in ("run", *ONE_SHOT)],
]


@pytest.mark.parametrize("argv", HELPS, ids=lambda argv: " ".join(argv) or "top")
def test_help_is_text_and_exit_0(argv: list[str]) -> None:
    outcome = invoke([*argv, "--help"])
    assert outcome.code == 0, outcome
    assert outcome.err == ""
    assert outcome.out.startswith("usage: visswarm-fly")
    assert "Traceback" not in outcome.out


def test_version() -> None:
    outcome = invoke(["--version"])
    assert outcome.code == 0 and outcome.out.startswith("visswarm-fly ")


def test_target_help_names_x_y_z_and_release_says_agents_is_required() -> None:
    target = invoke(["mission", "target", "--help"]).out
    assert "X Y Z" in target
    release = invoke(["mission", "release", "--help"]).out
    assert "required" in release and "default: every agent" not in release


def test_observe_writes_under_runs_by_default(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    outcome = invoke(["observe", "--neighbour", "2", "0", "0", "--resolution", "31", "60"])
    assert outcome.code == 0, outcome
    assert (tmp_path / "runs" / "observation.png").stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]
