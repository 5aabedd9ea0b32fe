"""The package's import graph against the layers docs/architecture.md draws.

Every import of the project's own modules counts: at the top of a module, inside a
function (a lazy import is still an edge) and under `if TYPE_CHECKING:`. A module may
import its own package and any package of a LOWER rank, never one of its own rank or
above; so the graph between packages has no cycle. `__main__.py` modules are entry points
(`python -m ...`) and may import anything, like `cli`. `bench/` imports the package only.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "visswarm_fly"

# Rank of each top-level package or module of visswarm_fly: imports go to lower ranks only.
RANKS: dict[str, int] = {
    # foundations: errors, safe text, clocks, the bounded YAML reader, argument types, the
    # ground station's orders, how the model's kernels are compiled
    "errors": 0, "textsafe": 0, "timebase": 0, "json_value": 0, "yaml_file": 1, "arguments": 1,
    "orders": 1, "jit": 1,
    # the model: controller, observation, world picture; the vehicle model
    "core": 2, "dynamics": 2,
    "mission": 3,  # the mission file: schema, the one loader, the one interpreter
    # pure decisions (lifecycle, safety, autopilot link); the wire format; run directories;
    # the SITL stub (PX4 over MAVLink: no shell talks to it but over UDP)
    "decisions": 4, "fadar": 4, "rundir": 4, "sitl": 4, "observe": 4,
    # shells over the decisions and the wire
    "security": 5, "sim": 5, "view": 5, "launch": 5,
    "agent": 6, "ground": 6, "sweep": 6,
    "dashboard": 7,  # serves a running station's snapshots
    "rehearsal": 8,  # agents, ground station and the SITL's vehicle in one process
    "station_command": 8,  # `visswarm-fly mission`: the ground station and its dashboard
    "demo": 9,  # SITL, agents, ground station and dashboard as processes
    "cli": 10,  # the command line: every subcommand
    "build_kernels": 10,  # compiles the agent's kernels ahead of time from its steps
}


def _unit(path: Path) -> str:
    """The top-level package or module of visswarm_fly that `path` belongs to."""
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@functools.cache
def _imported(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in `path`, wherever it stands."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.append((node.lineno, target))
            found += [(node.lineno, f"{target}.{alias.name}") for alias in node.names
                      if target == "visswarm_fly"]  # `from visswarm_fly import core`
    return found


@functools.cache
def _edges() -> list[tuple[str, str, str]]:
    """(importing unit, imported unit, where) for every import between two units."""
    edges = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "__main__.py":
            continue
        unit = _unit(path)
        for line, target in _imported(path):
            parts = target.split(".")
            if parts[0] != "visswarm_fly" or len(parts) < 2 or parts[1] == "__version__":
                continue
            if parts[1] != unit:
                edges.append((unit, parts[1], f"{path.relative_to(REPO)}:{line}"))
    return edges


def test_every_unit_has_a_rank() -> None:
    units = {_unit(p) for p in PACKAGE.rglob("*.py") if p.name != "__init__.py"
             or p.parent != PACKAGE}
    assert units - set(RANKS) == set(), "give each new package a rank (and a row in the docs)"
    assert set(RANKS) - units == set(), "a ranked package no longer exists"


def test_imports_only_go_down_the_layers() -> None:
    upward = [f"{where}: {src} (rank {RANKS[src]}) imports {dst} (rank {RANKS[dst]})"
              for src, dst, where in _edges() if RANKS[dst] >= RANKS[src]]
    assert upward == [], "\n".join(upward)


@pytest.mark.parametrize(("src", "dst"), [("sim", "agent"), ("ground", "dashboard"),
                                          ("fadar", "security"), ("core", "mission"),
                                          ("decisions", "agent"), ("decisions", "sim")])
def test_named_edges_are_absent(src: str, dst: str) -> None:
    found = [where for s, d, where in _edges() if (s, d) == (src, dst)]
    assert found == []


def test_the_graph_has_edges_to_check() -> None:
    """The premise: the walk sees the imports (a broken walk would pass everything)."""
    edges = {(s, d) for s, d, _ in _edges()}
    assert {("agent", "decisions"), ("sim", "decisions"), ("security", "fadar"),
            ("dashboard", "ground"), ("station_command", "dashboard")} <= edges


def test_bench_imports_the_package_never_the_tests() -> None:
    found = []
    for path in sorted((REPO / "bench").glob("*.py")):
        for line, target in _imported(path):
            if target.split(".")[0] == "tests":
                found.append(f"{path.relative_to(REPO)}:{line}: {target}")
    assert found == []
    assert any(t.startswith("visswarm_fly.") for p in (REPO / "bench").glob("*.py")
               for _, t in _imported(p)), "the walk must see bench's imports"


def _module_graph() -> dict[str, set[str]]:
    """Module -> the project's modules it imports (a package's __init__ counts as a module;
    a module importing its own parent package is not an edge: Python loads that first)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py") if p.name != "__main__.py"}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        for _, target in _imported(path):
            parts = target.split(".")
            while parts and ".".join(parts) not in modules:
                parts.pop()  # `from pkg.mod import name`: the module is pkg.mod
            found = ".".join(parts)
            if found and found != name and not name.startswith(found + "."):
                graph[name].add(found)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_no_module_imports_itself_in_a_circle() -> None:
    """Not even under TYPE_CHECKING: a typed protocol breaks such a circle, not a lazy import."""
    assert _cycles(_module_graph()) == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
