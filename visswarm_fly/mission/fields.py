"""Reading one mapping of a mission file, with every read naming its field.

`Section` is the small schema-walker the loader is built from: it pops the keys it is
asked for, checks types, ranges and finiteness, and `done()` rejects whatever is left
(unknown keys). Every failure is a `MissionError` of one line: `FILE: FIELD: PROBLEM`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.yaml_file import MAX_MAGNITUDE, BoundedLoader

T = TypeVar("T")
MISSING = object()
MAX_AGENTS = 100_000  # swarm.agents; what a run of that size costs is the simulator's check


class MissionError(InputError):
    """A mission file that cannot be flown: `FILE: FIELD: PROBLEM`."""


UniqueKeyLoader = BoundedLoader  # the name the loader used before the caps existed


class Section:
    """A mapping being read: every read names its field; `done()` rejects what is left."""

    def __init__(self, source: str, path: str, data: Any) -> None:
        self.source = source
        self.path = path
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise self.error(f"must be a mapping, got {kind(data)}", key=None)
        for key in data:
            if not isinstance(key, str):
                # YAML 1.1 reads a bare `on`/`off`/`yes` key as a boolean: say so.
                raise self.error(f"key {quoted(key)} is not a name (quote it)", key=None)
        self.data: dict[str, Any] = dict(data)

    def field(self, key: str | None) -> str:
        if key is None:
            return self.path or "(top level)"
        return f"{self.path}.{key}" if self.path else key

    def error(self, problem: str, key: str | None) -> MissionError:
        return MissionError(f"{self.source}: {self.field(key)}: {problem}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = MISSING) -> Any:
        if key in self.data:
            return self.data.pop(key)
        if default is MISSING:
            raise self.error("is required", key)
        return default

    def number(
        self,
        key: str,
        default: Any = MISSING,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
    ) -> Any:
        value = self.raw(key, default)
        if value is default or (value is None and default is None):
            return value
        return self.check_number(value, key, minimum=minimum, maximum=maximum, positive=positive)

    def check_number(
        self,
        value: Any,
        key: str,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(f"must be a number, got {kind(value)}", key)
        if isinstance(value, int) and abs(value) > MAX_MAGNITUDE:
            raise self.error(f"must be at most {MAX_MAGNITUDE:g} in size, got {quoted(value)}", key)
        number = float(value)
        if not math.isfinite(number):
            raise self.error(f"must be finite, got {quoted(value)}", key)
        if abs(number) > MAX_MAGNITUDE:
            raise self.error(f"must be at most {MAX_MAGNITUDE:g} in size, got {value:g}", key)
        if positive and number <= 0:
            raise self.error(f"must be > 0, got {value:g}", key)
        if minimum is not None and number < minimum:
            raise self.error(f"must be >= {minimum:g}, got {value:g}", key)
        if maximum is not None and number > maximum:
            raise self.error(f"must be <= {maximum:g}, got {value:g}", key)
        return number

    def integer(
        self,
        key: str,
        default: Any = MISSING,
        *,
        minimum: int | None = None,
        maximum: int = int(MAX_MAGNITUDE),
    ) -> Any:
        value = self.raw(key, default)
        if value is default:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(f"must be a whole number, got {kind(value)}", key)
        if minimum is not None and value < minimum:
            raise self.error(f"must be >= {minimum}, got {quoted(value)}", key)
        if value > maximum:
            raise self.error(f"must be <= {maximum}, got {quoted(value)}", key)
        return value

    def boolean(self, key: str, default: Any = MISSING) -> Any:
        value = self.raw(key, default)
        if value is default:
            return value
        if isinstance(value, str) and value.lower() in ("on", "off"):
            return value.lower() == "on"
        if not isinstance(value, bool):
            raise self.error(f"must be on/off (true/false), got {kind(value)}", key)
        return value

    def choice(self, key: str, default: str, choices: tuple[str, ...]) -> str:
        value = self.raw(key, default)
        if value not in choices:
            raise self.error(f"must be one of {', '.join(choices)}, got {quoted(value)}", key)
        return str(value)

    def string(self, key: str, default: Any = MISSING) -> Any:
        value = self.raw(key, default)
        if value is default:
            return value
        if not isinstance(value, str) or not value:
            raise self.error(f"must be a non-empty string, got {kind(value)}", key)
        return value

    def vector(self, key: str, length: int, default: Any = MISSING) -> Any:
        value = self.raw(key, default)
        if value is None and default is not MISSING:
            return default  # `key: null` is the default (a grid's center: null crashed)
        if value is default or value is None:
            return value
        return self.check_vector(value, key, length)

    def check_vector(self, value: Any, key: str, length: int) -> tuple[float, ...]:
        if not isinstance(value, list | tuple) or len(value) != length:
            raise self.error(f"must be a list of {length} numbers, got {kind(value)}", key)
        return tuple(self.check_number(v, key) for v in value)

    def section(self, key: str, *, required: bool = False) -> Section | None:
        if key not in self.data:
            if required:
                raise self.error("is required", key)
            return None
        value = self.data.pop(key)
        if value is None and not required:
            return None
        return Section(self.source, self.field(key), value)

    def done(self) -> None:
        if self.data:
            key = sorted(self.data)[0]
            raise self.error("unknown key", key)


def kind(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, str):
        return f"a string ({quoted(value)})"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    if isinstance(value, Mapping):
        return "a mapping"
    return f"{type(value).__name__} ({quoted(value)})"


def read(section: Section | None, reader: Callable[[Section], T]) -> T | None:
    if section is None:
        return None
    result = reader(section)
    section.done()
    return result


def optional_section(
    s: Section, key: str, base: T | None, reader: Callable[[Section, T], T], default: T
) -> T | None:
    """A sub-section that is `null` (off), absent (inherit `base`) or a mapping (on)."""
    if not s.has(key):
        return base
    sub = s.section(key)
    if sub is None:
        return None
    result = reader(sub, base if base is not None else default)
    sub.done()
    return result
