"""Reading typed, bounded fields out of one decoded JSON object (a message's
`fadar.message_decoding`): each read checks presence, type, range, finiteness and text
safety, and `finish()` refuses every field not read. Every failure is a
`MessageError(reason, detail)`; the details name the field as `WHAT.KEY`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Literal, overload

from visswarm_fly.fadar.messages import MAX_ID, MessageError, Vec3
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.textsafe import code_point, first_unsafe

IDENT = re.compile(r"^[A-Za-z0-9_.\-]{1,32}$")  # a sender, a state, a dropped reason


class FieldReader:
    """Reads typed fields out of one decoded object and insists nothing else is there."""

    def __init__(self, data: JsonObject, what: str) -> None:
        self.data = data
        self.what = what
        self.used = {"v"}

    def _get(self, key: str, optional: bool) -> JsonValue:
        self.used.add(key)
        if key not in self.data or self.data[key] is None:
            if optional:
                return None
            raise MessageError("invalid", f"{self.what}.{key} missing")
        return self.data[key]

    def _fail(self, key: str, problem: str) -> MessageError:
        return MessageError("invalid", f"{self.what}.{key} {problem}")

    @overload
    def number(self, key: str, lo: float, hi: float, optional: Literal[False] = False) -> float: ...
    @overload
    def number(self, key: str, lo: float, hi: float, optional: bool) -> float | None: ...
    def number(self, key: str, lo: float, hi: float, optional: bool = False) -> float | None:
        value = self._get(key, optional)
        if value is None:
            return None
        if (type(value) is int or type(value) is float) and math.isfinite(value) and (
            lo <= value <= hi
        ):
            return float(value)  # what `_check_number` returns; else it says why not
        return check_number(value, lo, hi, lambda p: self._fail(key, p))

    @overload
    def integer(self, key: str, lo: int, hi: int, optional: Literal[False] = False) -> int: ...
    @overload
    def integer(self, key: str, lo: int, hi: int, optional: bool) -> int | None: ...
    def integer(self, key: str, lo: int, hi: int, optional: bool = False) -> int | None:
        value = self._get(key, optional)
        if value is None:
            return None
        if type(value) is not int:
            raise self._fail(key, f"is not an integer: {value!r}"[:80])
        if not lo <= value <= hi:
            raise self._fail(key, f"{value} outside [{lo}, {hi}]")
        return value

    @overload
    def boolean(self, key: str, optional: Literal[False] = False) -> bool: ...
    @overload
    def boolean(self, key: str, optional: bool) -> bool | None: ...
    def boolean(self, key: str, optional: bool = False) -> bool | None:
        value = self._get(key, optional)
        if value is not None and type(value) is not bool:
            raise self._fail(key, "is not true/false")
        return value

    @overload
    def text(
        self, key: str, max_len: int, optional: Literal[False] = False, ident: bool = False,
        document: bool = False,
    ) -> str: ...
    @overload
    def text(
        self, key: str, max_len: int, optional: bool, ident: bool = False,
        document: bool = False,
    ) -> str | None: ...
    def text(
        self, key: str, max_len: int, optional: bool = False, ident: bool = False,
        document: bool = False,
    ) -> str | None:
        """A string of at most `max_len` characters without control characters (a
        `document` may have TAB, LF, CR: `textsafe.first_unsafe`)."""
        value = self._get(key, optional)
        if value is None:
            return None
        if not isinstance(value, str) or len(value) > max_len:
            raise self._fail(key, f"is not a string of at most {max_len} characters")
        unsafe = first_unsafe(value, document)
        if unsafe is not None:
            raise self._fail(key, f"has control character {code_point(unsafe)}")
        if ident and not IDENT.match(value):
            raise self._fail(key, f"{value!r} is not an identifier"[:80])
        return value

    @overload
    def vec3(self, key: str, bound: float, optional: Literal[False] = False) -> Vec3: ...
    @overload
    def vec3(self, key: str, bound: float, optional: bool) -> Vec3 | None: ...
    def vec3(self, key: str, bound: float, optional: bool = False) -> Vec3 | None:
        value = self._get(key, optional)
        if value is None:
            return None
        if not isinstance(value, list) or len(value) != 3:
            raise self._fail(key, "is not a list of 3 numbers")
        x, y, z = value
        if type(x) is float and type(y) is float and type(z) is float and (
            -bound <= x <= bound and -bound <= y <= bound and -bound <= z <= bound
        ):
            return (x, y, z)  # in bounds, so finite: what the checks below return
        fail = lambda p: self._fail(key, p)  # noqa: E731
        a, b, c = (float(check_number(x, -bound, bound, fail)) for x in value)
        return (a, b, c)

    def ids(self, key: str, max_count: int = 64) -> tuple[int, ...]:
        """A list of at most `max_count` distinct agent ids (absent: empty)."""
        value = self._get(key, optional=True)
        if value is None:
            return ()
        if not isinstance(value, list) or len(value) > max_count:
            raise self._fail(key, f"is not a list of at most {max_count} ids")
        ids = [x for x in value if type(x) is int and 1 <= x <= MAX_ID]
        if len(ids) != len(value) or len(set(ids)) != len(ids):
            raise self._fail(key, f"is not a list of distinct ids in [1, {MAX_ID}]")
        return tuple(ids)

    def mapping(self, key: str) -> JsonObject:
        value = self._get(key, optional=True)
        if value is None:
            return {}
        if not isinstance(value, dict) or len(value) > 512:
            raise self._fail(key, "is not an object of at most 512 entries")
        return value

    def finish(self) -> None:
        if self.used.issuperset(self.data):
            return
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise MessageError("invalid", f"{self.what}: unknown field {unknown[0]!r}"[:120])


def check_number(
    value: JsonValue, lo: float, hi: float, fail: Callable[[str], MessageError]
) -> float:
    if not (type(value) is int or type(value) is float):
        raise fail(f"is not a number: {value!r}"[:80])
    if not math.isfinite(value):
        raise MessageError("non_finite", "number is not finite")
    if not lo <= value <= hi:
        raise fail(f"{value} outside [{lo}, {hi}]")
    return float(value)


__all__ = ["IDENT", "FieldReader", "check_number"]
