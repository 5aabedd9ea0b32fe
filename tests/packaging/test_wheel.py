"""The wheel stands alone: installed outside the checkout it finds its bundled missions.

Built from a copy of the sources (a stale build/ of the checkout cannot leak into it) with
`pip wheel --no-deps --no-build-isolation` (this interpreter's setuptools and wheel: no
network), installed with --no-deps into a fresh venv that does not see the checkout: its
only other path is this environment's site-packages, for the dependencies (a plain path
line in a .pth file: the .pth files there, e.g. an editable install's finder, are not run).
Every command runs from a temporary directory without PYTHONPATH.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_every_package_of_the_source_tree_is_in_the_wheel() -> None:
    listed = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    inits = (ROOT / "visswarm_fly").rglob("__init__.py")
    packages = {".".join(p.parent.relative_to(ROOT).parts) for p in inits}
    assert set(listed["packages"]) == packages | {"visswarm_fly.missions"}
    assert listed["package-dir"]["visswarm_fly.missions"] == "mission"


def _run(command: list[str], cwd: Path, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    done = subprocess.run(
        command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert done.returncode == 0, f"{command}: {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done


@pytest.mark.slow
def test_installed_wheel_runs_the_demo_help_and_a_bundled_mission(tmp_path: Path) -> None:
    source = tmp_path / "src"
    source.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("visswarm_fly", "mission"):
        shutil.copytree(ROOT / name, source / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    work = tmp_path / "elsewhere"
    work.mkdir()
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
          "--no-index", "-q", "-w", str(dist), str(source)], work)
    (wheel,) = dist.glob("visswarm_fly-*.whl")

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], work)
    python = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
          "--no-index", "-q", str(wheel)], work)
    purelib = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    site = Path(_run([str(python), "-c", purelib], work).stdout.strip())
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")

    where = _run([str(python), "-c", "import visswarm_fly; print(visswarm_fly.__file__)"], work)
    assert Path(where.stdout.strip()).is_relative_to(site)  # the wheel's copy, not the checkout

    cli = str(venv / "bin" / "visswarm-fly")
    assert "--mission" in _run([cli, "demo", "--help"], work).stdout
    from_demo = _run([str(python), "-c",
                      "from visswarm_fly.demo.scaled import default_demo_mission as d; print(d())"],
                     work)
    assert Path(from_demo.stdout.strip()) == site / "visswarm_fly" / "missions" / "demo.yaml"

    _run([cli, "sim", "shared-goal", "--duration", "2", "--out", "run"], work)
    summary = json.loads((work / "run" / "summary.json").read_text())
    assert summary["mission"] == "shared-goal" and summary["sim_time"] == 2.0
    assert summary["pairs_below_3m"] == 0
    # the replay page's assets (three.js, the viewer) are package data of the wheel
    _run([cli, "view", "run", "-o", "run.html"], work)
    page = (work / "run.html").read_text()
    assert "OrbitControls" in page and "replay-data" in page
    dashboard = "from visswarm_fly.dashboard.page import dashboard_page as d; print(len(d()))"
    assert int(_run([str(python), "-c", dashboard], work).stdout) > 700_000  # three.js inline
    # the bundled sweep studies are package data too (mission/sweeps/)
    planned = _run([cli, "sweep", "range-limit", "--plan", "--out", "sweep"], work).stdout
    assert "= 120 runs" in planned
