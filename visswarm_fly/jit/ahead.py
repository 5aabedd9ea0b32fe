"""The model's kernels compiled ahead of time: the build's files, freshness, checked calls.

`python -m visswarm_fly.build_kernels` compiles, with `numba.pycc`, every function the
onboard agent's step calls from Python, for the argument types it calls it with, into the
extension module `_kernels` beside this file, and writes `_kernels.json`: each function's
qualified name, its export name and argument types, and the digest of what the build
depends on (the model's source files, numpy's and Python's versions). Loading needs
neither numba nor llvmlite.

Native code trusts its arguments (a wrong dtype reads memory as something else), so each
compiled entry checks every argument against the compiled signature first: arrays by
dtype, dimensions, C order and writability; scalars by kind.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import platform
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np

F = TypeVar("F", bound=Callable[..., object])

HERE = Path(__file__).resolve().parent
EXTENSION = "_kernels"
MANIFEST = HERE / f"{EXTENSION}.json"
# What a build depends on: the source of every compiled function and of what it calls.
SOURCE_DIRS = ("core", "dynamics")


def build_digest() -> str:
    """sha256 over the model's source files (`SOURCE_DIRS`), numpy's and Python's versions."""
    digest = hashlib.sha256()
    package = HERE.parent
    for folder in SOURCE_DIRS:
        for path in sorted((package / folder).glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    digest.update(f"numpy {np.__version__} python {platform.python_version()}".encode())
    return digest.hexdigest()


@dataclass(frozen=True)
class ArgumentType:
    """One compiled argument: an array (`ndim` > 0) of `dtype`, or a scalar of `dtype`."""

    dtype: str
    ndim: int = 0
    contiguous: bool = True
    readonly: bool = False

    def check(self) -> Callable[[object], bool]:
        """A fast test of one value against this type (built once per compiled entry)."""
        if self.ndim:
            dtype, ndim = np.dtype(self.dtype), self.ndim
            contiguous, readonly = self.contiguous, self.readonly

            def array(value: object) -> bool:
                if type(value) is not np.ndarray or value.ndim != ndim or value.dtype != dtype:
                    return False
                flags = value.flags
                return (not contiguous or flags.c_contiguous) and (readonly or flags.writeable)

            return array
        if self.dtype == "float64":
            return lambda value: type(value) is float or type(value) is np.float64
        if self.dtype == "bool":
            return lambda value: type(value) is bool or type(value) is np.bool_
        if self.dtype.startswith(("int", "uint")):
            scalar = np.dtype(self.dtype).type
            return lambda value: type(value) is int or type(value) is scalar
        return lambda value: False

    def as_json(self) -> dict[str, object]:
        return {"dtype": self.dtype, "ndim": self.ndim, "contiguous": self.contiguous,
                "readonly": self.readonly}


_PYTHON_CALLS: dict[str, int] = {}


def python_calls() -> dict[str, int]:
    """Calls, by qualified name, of decorated functions that ran as Python in `ahead` mode."""
    return dict(_PYTHON_CALLS)


def qualified_name(function: Callable[..., object]) -> str:
    return f"{function.__module__}.{function.__qualname__}"


class CompiledEntry:
    """A compiled function behind its argument check (one or more compiled signatures)."""

    def __init__(self, name: str,
                 overloads: Sequence[tuple[tuple[ArgumentType, ...], Callable[..., object]]],
                 ) -> None:
        self.name = name
        self.overloads = tuple(overloads)
        self._checked = tuple((len(types), tuple(t.check() for t in types), native)
                              for types, native in self.overloads)
        self.__name__ = name.rpartition(".")[2]

    def __call__(self, *args: object) -> object:
        for count, checks, native in self._checked:
            if count == len(args):
                for check, value in zip(checks, args, strict=True):
                    if not check(value):
                        break
                else:
                    return native(*args)
        wanted = " or ".join(", ".join(f"{t.dtype}[{t.ndim}d]" if t.ndim else t.dtype
                                       for t in types) for types, _ in self.overloads)
        got = ", ".join(f"{a.dtype.name}[{a.ndim}d]" if isinstance(a, np.ndarray)
                        else type(a).__name__ for a in args)
        raise TypeError(f"{self.name}: compiled ahead of time for ({wanted}), called with "
                        f"({got})")


def _as_python(function: F) -> F:
    """`function` itself, counting its calls and saying once on stderr that it runs so."""
    name = qualified_name(function)

    @functools.wraps(function)
    def run_as_python(*args: object) -> object:
        if name not in _PYTHON_CALLS:
            print(f"visswarm-fly: kernel {name} was not compiled ahead of time: it runs as "
                  "Python", file=sys.stderr)
        _PYTHON_CALLS[name] = _PYTHON_CALLS.get(name, 0) + 1
        return function(*args)

    return run_as_python  # type: ignore[return-value]


class CompiledKernels:
    """The loaded build: hands each decorated function its compiled entry."""

    def __init__(self, module: object,
                 entries: dict[str, list[tuple[str, tuple[ArgumentType, ...]]]]) -> None:
        self._entries = {
            name: CompiledEntry(name, [(types, getattr(module, export))
                                       for export, types in overloads])
            for name, overloads in entries.items()}

    def entry(self, function: F) -> F:
        found = self._entries.get(qualified_name(function))
        return _as_python(function) if found is None else found  # type: ignore[return-value]


def read_manifest(path: Path) -> dict[str, list[tuple[str, tuple[ArgumentType, ...]]]]:
    """The compiled functions of a build's manifest (raises ValueError when it is stale)."""
    data = json.loads(path.read_text())
    if data.get("digest") != build_digest():
        raise ValueError(f"{path.name} is stale (the model's source, numpy or Python changed "
                         "since it was built)")
    return {name: [(o["export"], tuple(ArgumentType(**a) for a in o["args"]))
                   for o in overloads]
            for name, overloads in data["functions"].items()}


def load(required: bool) -> CompiledKernels | None:
    """The build, or (unless `required`) None with one line on stderr saying why not."""
    try:
        entries = read_manifest(MANIFEST)
        module = importlib.import_module(f"visswarm_fly.jit.{EXTENSION}")
    except (OSError, ValueError, ImportError, KeyError, TypeError) as error:
        reason = (f"no kernels compiled ahead of time ({error}); run `python -m "
                  "visswarm_fly.build_kernels`")
        if required:
            raise RuntimeError(reason) from error
        print(f"visswarm-fly: {reason}; numba compiles them", file=sys.stderr)
        return None
    return CompiledKernels(module, entries)
