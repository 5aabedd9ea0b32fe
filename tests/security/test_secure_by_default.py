"""Secure by default: `agent` and `mission` need `--keys DIR` or an explicit `--insecure`
(real processes; the insecure ones really start and print the warning)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.ports import free_port_block
from visswarm_fly.fadar.codec import INSECURE_WARNING

REPO = Path(__file__).resolve().parents[2]
MISSION = str(REPO / "mission" / "demo.yaml")

pytestmark = pytest.mark.timeout(90)


def _cli(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "visswarm_fly.cli", *argv],
        capture_output=True, text=True, timeout=80,
    )


@pytest.mark.parametrize(
    "argv",
    [
        ["agent", "--id", "3", "--connect", "udpin://127.0.0.1:1"],
        ["mission", "run", MISSION, "--out", "{out}"],
        ["mission", "land"],
        ["mission", "status"],
    ],
    ids=["agent", "mission-run", "mission-land", "mission-status"],
)
def test_neither_keys_nor_insecure_exits_2_with_one_line(argv: list[str], tmp_path: Path) -> None:
    done = _cli(*[a.replace("{out}", str(tmp_path / "run")) for a in argv])
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "--keys DIR is required" in lines[0] and "--insecure" in lines[0], lines[0]
    assert done.stdout == ""


def test_keys_and_insecure_together_are_refused() -> None:
    done = _cli("mission", "land", "--keys", "/nonexistent", "--insecure")
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "not allowed with" in done.stderr


def test_a_key_directory_without_the_nodes_key_exits_2(tmp_path: Path, swarm_keys: Path) -> None:
    done = _cli("agent", "--id", "9", "--connect", "udpin://127.0.0.1:1", "--keys",
                str(swarm_keys))
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "agent-9" in done.stderr
    missing = _cli("mission", "land", "--keys", str(tmp_path / "nowhere"))
    assert missing.returncode == 2 and "--keys: not a directory" in missing.stderr


def test_insecure_runs_and_warns_on_every_start() -> None:
    port = free_port_block(2)
    zenoh = ("--zenoh-listen", f"tcp/127.0.0.1:{port}", "--zenoh-connect",
             f"tcp/127.0.0.1:{port + 1}")
    status = _cli("mission", "status", "--wait", "0.5", "--swarm", "lonely", *zenoh, "--insecure")
    assert status.returncode == 1, status.stderr  # it ran: nobody answered
    assert INSECURE_WARNING in status.stderr.splitlines()[0]
    agent = _cli("agent", "--id", "1", "--connect", f"udpin://127.0.0.1:{port + 1}",
                 "--connect-timeout", "1", "--swarm", "lonely", "--mission", MISSION, *zenoh,
                 "--insecure")
    assert agent.returncode == 1, agent.stderr  # it ran: no autopilot answered
    assert INSECURE_WARNING in agent.stderr.splitlines()[0]
