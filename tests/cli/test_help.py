"""Every subcommand's --help works (exit 0, text on stdout, nothing on stderr)."""

from __future__ import annotations

import pytest

from tests.cli.invoke import invoke
from visswarm_fly.cli import COMMANDS
from visswarm_fly.ground.command import ONE_SHOT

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
