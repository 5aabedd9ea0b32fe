"""The values a JSON or YAML document holds, as Python types.

`JsonValue` is what `json.loads` gives and what `yaml.safe_load` gives for our files (its
dates and sets no file of ours uses); `JsonObject` one mapping of them (a summary.json, a
mission section). A value read from a file is narrowed with `isinstance` before use: the
reader checks the shape, it never trusts it. What we write is typed by its own records
(`dict[str, object]` where the shape is open), since `dict` is invariant in its values.
"""

from __future__ import annotations

from typing import TypeAlias

JsonValue: TypeAlias = "bool | int | float | str | list[JsonValue] | dict[str, JsonValue] | None"
JsonObject: TypeAlias = dict[str, JsonValue]
