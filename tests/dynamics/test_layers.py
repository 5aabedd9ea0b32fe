"""The vehicle model's place in the layers (docs/architecture.md): it imports nothing of the
project but the compiler of its kernel (`jit`), and the SITL stub imports of the project only
`errors`, the bounded YAML reader, the vehicle model and, for scripted traffic, the mission's
`world.traffic` reader and its `Traffic` (its command line, `command.py`, also the shared
argument checks)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "visswarm_fly"


def project_imports(package: str, skip: tuple[str, ...] = ()) -> set[str]:
    """The visswarm_fly modules imported anywhere in `package` (lazy imports included)."""
    found: set[str] = set()
    for path in (PACKAGE / package).glob("*.py"):
        if path.name in skip:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module:
                found.add(node.module)
            elif isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
    return {name for name in found if name.startswith("visswarm_fly")}


def outside(imports: set[str], allowed: tuple[str, ...]) -> set[str]:
    return {m for m in imports if not any(m == a or m.startswith(a + ".") for a in allowed)}


def test_the_vehicle_model_imports_nothing_of_the_project() -> None:
    imports = project_imports("dynamics")
    assert imports, "the scan found no import at all: its premise broke"
    assert outside(imports, ("visswarm_fly.dynamics", "visswarm_fly.jit")) == set()


def test_the_sitl_stub_imports_only_errors_and_the_vehicle_model() -> None:
    # __main__ is the module entry (`python -m visswarm_fly.sitl`) and command.py the command
    # line's (arguments.py); the stub itself stands in for PX4.
    imports = project_imports("sitl", skip=("__main__.py", "command.py"))
    assert "visswarm_fly.dynamics" in imports
    allowed = (
        "visswarm_fly.sitl",
        "visswarm_fly.errors",
        "visswarm_fly.yaml_file",
        "visswarm_fly.dynamics",
        # scripted traffic (sitl/traffic.py): the mission's own schema and path motion
        "visswarm_fly.mission.world",
        "visswarm_fly.mission.fields",
        "visswarm_fly.core.obstacles",
    )
    assert outside(imports, allowed) == set()
