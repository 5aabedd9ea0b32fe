"""Reading one mapping of a mission file, with every read naming its field.

`Section` is the small schema-walker the loader is built from: it pops the keys it is
asked for, checks types, ranges and finiteness, and `done()` rejects whatever is left
(unknown keys). Every failure is a `MissionError` of one line: `FILE: FIELD: PROBLEM`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Literal, TypeVar, overload

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.json_value import JsonValue
from visswarm_fly.yaml_file import MAX_MAGNITUDE, BoundedLoader

T = TypeVar("T")
D = TypeVar("D")  # a read's default: what it gives when the key is absent
C = TypeVar("C", bound=str)  # one of a choice's words (a Literal type where the field has one)
MISSING = object()
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]
MAX_AGENTS = 100_000  # swarm.agents; what a run of that size costs is the simulator's check


class MissionError(InputError):
    """A mission file that cannot be flown: `FILE: FIELD: PROBLEM`."""


UniqueKeyLoader = BoundedLoader  # the name the loader used before the caps existed


class Section:
    """A mapping being read: every read names its field; `done()` rejects what is left."""

    def __init__(self, source: str, path: str, data: object) -> None:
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
        self.data: dict[str, JsonValue] = dict(data)

    def field(self, key: str | None) -> str:
        if key is None:
            return self.path or "(top level)"
        return f"{self.path}.{key}" if self.path else key

    def error(self, problem: str, key: str | None) -> MissionError:
        return MissionError(f"{self.source}: {self.field(key)}: {problem}")

    def has(self, key: str) -> bool:
        return key in self.data

    @overload
    def raw(self, key: str) -> JsonValue: ...
    @overload
    def raw(self, key: str, default: D) -> JsonValue | D: ...
    def raw(self, key: str, default: object = MISSING) -> object:
        if key in self.data:
            return self.data.pop(key)
        if default is MISSING:
            raise self.error("is required", key)
        return default

    @overload
    def number(
        self, key: str, *, minimum: float | None = None, maximum: float | None = None,
        positive: bool = False,
    ) -> float: ...
    @overload
    def number(
        self, key: str, default: D, *, minimum: float | None = None,
        maximum: float | None = None, positive: bool = False,
    ) -> float | D: ...
    def number(
        self,
        key: str,
        default: object = MISSING,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
    ) -> object:
        value = self.raw(key, default)
        if value is default or (value is None and default is None):
            return value
        return self.check_number(value, key, minimum=minimum, maximum=maximum, positive=positive)

    def check_number(
        self,
        value: object,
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

    @overload
    def integer(
        self, key: str, *, minimum: int | None = None, maximum: int = int(MAX_MAGNITUDE)
    ) -> int: ...
    @overload
    def integer(
        self, key: str, default: D, *, minimum: int | None = None,
        maximum: int = int(MAX_MAGNITUDE),
    ) -> int | D: ...
    def integer(
        self,
        key: str,
        default: object = MISSING,
        *,
        minimum: int | None = None,
        maximum: int = int(MAX_MAGNITUDE),
    ) -> object:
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

    @overload
    def boolean(self, key: str) -> bool: ...
    @overload
    def boolean(self, key: str, default: D) -> bool | D: ...
    def boolean(self, key: str, default: object = MISSING) -> object:
        value = self.raw(key, default)
        if value is default:
            return value
        if isinstance(value, str) and value.lower() in ("on", "off"):
            return value.lower() == "on"
        if not isinstance(value, bool):
            raise self.error(f"must be on/off (true/false), got {kind(value)}", key)
        return value

    def choice(self, key: str, default: C, choices: tuple[C, ...]) -> C:
        value = self.raw(key, default)
        for choice in choices:
            if value == choice:
                return choice
        raise self.error(f"must be one of {', '.join(choices)}, got {quoted(value)}", key)

    @overload
    def string(self, key: str) -> str: ...
    @overload
    def string(self, key: str, default: D) -> str | D: ...
    def string(self, key: str, default: object = MISSING) -> object:
        value = self.raw(key, default)
        if value is default:
            return value
        if not isinstance(value, str) or not value:
            raise self.error(f"must be a non-empty string, got {kind(value)}", key)
        return value

    # Without a default, `key: null` gives None (the overloads name the list only).
    @overload
    def vector(self, key: str, length: Literal[2]) -> Vec2: ...
    @overload
    def vector(self, key: str, length: Literal[3]) -> Vec3: ...
    @overload
    def vector(self, key: str, length: Literal[2], default: D) -> Vec2 | D: ...
    @overload
    def vector(self, key: str, length: Literal[3], default: D) -> Vec3 | D: ...
    def vector(self, key: str, length: int, default: object = MISSING) -> object:
        value = self.raw(key, default)
        if value is None and default is not MISSING:
            return default  # `key: null` is the default (a grid's center: null crashed)
        if value is default:
            return value
        return self.check_vector(value, key, length)

    @overload
    def check_vector(self, value: object, key: str, length: Literal[3]) -> Vec3: ...
    @overload
    def check_vector(self, value: object, key: str, length: Literal[4]) -> Vec4: ...
    @overload
    def check_vector(self, value: object, key: str, length: int) -> tuple[float, ...]: ...
    def check_vector(self, value: object, key: str, length: int) -> tuple[float, ...]:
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


def kind(value: object) -> str:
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


def whole_numbers(value: object, length: int, minimum: int | None = None) -> tuple[int, ...] | None:
    """`value` as `length` whole numbers (each >= `minimum` when given), or None when it is
    no list (or tuple) of that many."""
    if not isinstance(value, list | tuple) or len(value) != length:
        return None
    numbers = tuple(v for v in value if isinstance(v, int) and not isinstance(v, bool))
    if len(numbers) != length or (minimum is not None and any(v < minimum for v in numbers)):
        return None
    return numbers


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
