"""The JSON run log and the handed-out mission file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from visswarm_fly.agent.mission_wait import mission_from_text
from visswarm_fly.agent.run_log import RunLog
from visswarm_fly.fadar.messages import mission_text_hash
from visswarm_fly.mission.loader import MissionError

MISSION = "name: handed\nswarm:\n  agents: 2\n  start:\n    positions: [[0, 0, 5], [6, 0, 5]]\n"


def test_run_log_writes_one_json_object_per_line(tmp_path: Path) -> None:
    log = RunLog(tmp_path, 3)
    log.event("loop", period=0.0333, values=np.array([1.0, 2.0]), bad=math.nan, when=(1, 2))
    log.event("stop")
    log.close()
    assert log.path is not None and log.path.name.startswith("agent-3-")
    lines = [json.loads(line) for line in log.path.read_text().splitlines()]
    assert [line["event"] for line in lines] == ["loop", "stop"]
    assert lines[0]["agent"] == 3 and lines[0]["values"] == [1.0, 2.0]
    assert lines[0]["bad"] is None and lines[0]["when"] == [1, 2]
    log.event("after close")  # ignored, no error


def test_run_log_without_directory_writes_nothing() -> None:
    log = RunLog(None, 1)
    log.event("x")
    assert log.path is None


def test_handed_out_mission_is_kept_and_loaded(tmp_path: Path) -> None:
    digest = mission_text_hash(MISSION)
    mission = mission_from_text(MISSION, digest, str(tmp_path))
    assert mission.name == "handed" and mission.agent_ids == (1, 2)
    assert (tmp_path / f"mission-{digest[:12]}.yaml").read_text() == MISSION


def test_bad_handed_out_mission_is_a_mission_error(tmp_path: Path) -> None:
    text = MISSION + "bogus: 1\n"
    with pytest.raises(MissionError, match="bogus"):
        mission_from_text(text, mission_text_hash(text), str(tmp_path))


def test_a_hand_out_flies_its_verified_text_never_a_file_a_path_could_swap(
    tmp_path: Path,
) -> None:
    import os
    import tempfile

    digest = mission_text_hash(MISSION)
    name = f"mission-{digest[:12]}.yaml"
    planted = Path(tempfile.gettempdir()) / name  # where the text used to be written, and read
    planted.unlink(missing_ok=True)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    try:
        planted.symlink_to(victim)  # another user's link at the predictable temp path
        assert mission_from_text(MISSION, digest, None).name == "handed"
        assert victim.read_text() == "precious"  # nothing written through it
        # the copy beside the run log: exclusive, owner-only, never through a link
        elsewhere = tmp_path / "elsewhere.yaml"
        (tmp_path / "logs").mkdir()
        (tmp_path / "logs" / name).symlink_to(elsewhere)
        assert mission_from_text(MISSION, digest, str(tmp_path / "logs")).name == "handed"
        assert not elsewhere.exists()
        fresh = tmp_path / "fresh"
        mission_from_text(MISSION, digest, str(fresh))
        assert (fresh / name).read_text() == MISSION
        assert os.stat(fresh / name).st_mode & 0o777 == 0o600
    finally:
        planted.unlink(missing_ok=True)
