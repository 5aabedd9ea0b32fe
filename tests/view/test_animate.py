"""`visswarm-fly animate`: a GIF of a real simulated run with the frames it should have, an
MP4 through the video extra's bundled ffmpeg, and the refusals (exit 2, one line)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from PIL import Image

from tests.cli.invoke import assert_refused, invoke
from visswarm_fly.view.animation import VIDEO_EXTRA, frame_count

ROOT = Path(__file__).resolve().parents[2]


def test_a_gif_with_one_frame_per_fps_over_speed_seconds(sim_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.gif"
    outcome = invoke(["animate", str(sim_run), "-o", str(out), "--fps", "5", "--speed", "2"],
                     timeout=240.0)
    assert outcome.code == 0, outcome
    expected = frame_count(8.0, 5, 2.0)
    assert expected == 21  # 8 s of run at 2.5 frames per run second, both ends
    with Image.open(out) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == expected
        assert gif.size == (768, 512)
    assert f"{expected} frames" in outcome.out


def test_an_mp4_through_the_bundled_ffmpeg(sim_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.mp4"
    outcome = invoke(["animate", str(sim_run), "-o", str(out), "--fps", "4", "--speed", "4"],
                     timeout=240.0)
    assert outcome.code == 0, outcome
    assert out.read_bytes()[4:8] == b"ftyp"  # an ISO media file (MP4)


def test_a_bad_suffix_is_refused(sim_run: Path, tmp_path: Path) -> None:
    for name in ("run.avi", "run"):
        argv = ["animate", str(sim_run), "-o", str(tmp_path / name)]
        line = assert_refused(invoke(argv), argv)
        assert ".gif or .mp4" in line
        assert not (tmp_path / name).exists()


def test_mp4_without_the_video_extra_names_the_extra(sim_run: Path, tmp_path: Path) -> None:
    """imageio_ffmpeg made unimportable in a real process (as where the extra is missing)."""
    out = tmp_path / "run.mp4"
    code = (
        "import sys; sys.modules['imageio_ffmpeg'] = None\n"
        "from visswarm_fly.cli import main\n"
        f"sys.exit(main(['animate', {str(sim_run)!r}, '-o', {str(out)!r}]))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env=env, check=False)
    assert done.returncode == 2, done
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and VIDEO_EXTRA in lines[0], lines
    assert not out.exists()
