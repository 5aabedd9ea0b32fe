"""The mission files shipped with visswarm-fly, found by name (`visswarm-fly sim shared-goal`).

They are the repository's `mission/*.yaml`. In a checkout they are read from there; an
installed wheel carries them as package data, `visswarm_fly/missions/*.yaml`
(pyproject.toml maps that package to `mission/`), found with importlib.resources.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from visswarm_fly.errors import InputError

_SOURCE_ROOT = Path(__file__).resolve().parents[2]


def bundled_dir() -> Path | None:
    """The directory of the shipped missions: the checkout's `mission/`, else the installed
    package data; None when neither is there."""
    if (_SOURCE_ROOT / "pyproject.toml").is_file() and (_SOURCE_ROOT / "mission").is_dir():
        return _SOURCE_ROOT / "mission"
    packaged = resources.files("visswarm_fly") / "missions"
    if packaged.is_dir():
        return Path(str(packaged))  # the package is installed as files, not zipped
    return None


def bundled_names() -> list[str]:
    """The names of the shipped missions (file stems), sorted."""
    folder = bundled_dir()
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder is not None else []


def bundled_mission(name: str) -> Path:
    """The shipped mission `name` (with or without `.yaml`); InputError when there is none."""
    stem = name.removesuffix(".yaml")
    folder = bundled_dir()
    path = folder / f"{stem}.yaml" if folder is not None else None
    if path is None or not path.is_file():
        known = ", ".join(bundled_names()) or "none found"
        raise InputError(f"{name}: mission: no such file or bundled mission (bundled: {known})")
    return path


def resolve_mission(argument: str | Path) -> Path:
    """A mission argument as a file: the file itself when it exists, else the bundled
    mission of that name (a bare name such as `shared-goal`)."""
    path = Path(argument)
    if path.exists() or len(path.parts) != 1:
        return path  # a path: the loader reads it (and names it when it cannot)
    return bundled_mission(str(argument))
