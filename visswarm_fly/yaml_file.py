"""Reading a user's text file (mission, fleet, neighbour list) with bounded cost.

Every file the command line reads goes through `read_text` (size cap, UTF-8, one-line
errors) and, when it is YAML, `parse_yaml`: a SafeLoader that rejects duplicate and
unhashable keys and caps nesting depth and alias expansion, so a small hostile file
cannot take seconds, gigabytes or the interpreter's recursion limit. Every failure is an
`InputError` of one line, `FILE: WHERE: PROBLEM`.
"""

from __future__ import annotations

import collections.abc
import copy
import functools
from collections.abc import Hashable
from pathlib import Path

import yaml

from visswarm_fly.errors import InputError, quoted
from visswarm_fly.json_value import JsonValue

MAX_FILE_BYTES = 1_000_000  # a 1000-agent positions list is ~40 kB; 1 MB is far beyond
MAX_DEPTH = 50  # nesting levels of YAML collections (a mission needs 5)
MAX_NODES = 200_000  # scalar + collection nodes after alias expansion
MAX_ALIASES = 1_000  # `*alias` uses in one document
MAX_DIGITS = 40  # of a whole number
# No number in a mission or fleet file is larger than this in size (m, s, Hz, gains): 1000 km,
# 11 days. Tighter bounds are each field's own; this one keeps every number far from overflow.
MAX_MAGNITUDE = 1e6


def read_text(path: str | Path, *, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of `path` (at most `limit` bytes), or one-line InputError."""
    file = Path(path)
    try:
        with file.open("rb") as handle:
            data = handle.read(limit + 1)
    except OSError as error:
        raise InputError(f"{file}: cannot read: {error.strerror or error}") from None
    if len(data) > limit:
        raise InputError(f"{file}: file: larger than {limit // 1000} kB, refused")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise InputError(f"{file}: line {line}: not UTF-8 text (byte {error.start})") from None


class BoundedLoader(yaml.SafeLoader):
    """SafeLoader with caps on depth, nodes after alias expansion and alias count, that
    rejects a key given twice in one mapping (YAML keeps the last silently) and keys
    that are not scalars."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0  # nodes composed so far, each alias counting its whole subtree
        self._aliases = 0
        self._sizes: dict[int, int] = {}  # id(node) -> expanded size of the subtree

    def compose_node(self, parent: yaml.Node | None, index: yaml.Node | int | None) -> yaml.Node:
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                self._fail(f"more than {MAX_ALIASES} aliases")
            node = super().compose_node(parent, index)
            self._grow(self._sizes.get(id(node), 1))
            return node
        self._depth += 1
        if self._depth > MAX_DEPTH:
            self._fail(f"nested deeper than {MAX_DEPTH} levels")
        before = self._nodes
        node = super().compose_node(parent, index)
        self._depth -= 1
        self._grow(1)
        self._sizes[id(node)] = self._nodes - before
        return node

    def _grow(self, count: int) -> None:
        self._nodes += count
        if self._nodes > MAX_NODES:
            self._fail(f"more than {MAX_NODES} values (after expanding aliases)")

    def _fail(self, problem: str) -> None:
        raise yaml.composer.ComposerError(None, None, problem, self.peek_event().start_mark)


def _construct_mapping(loader: BoundedLoader, node: yaml.MappingNode) -> dict[Hashable, object]:
    seen: set[Hashable] = set()
    for key_node, _ in node.value:
        if not isinstance(key_node, yaml.ScalarNode):
            raise yaml.constructor.ConstructorError(
                None, None, "a key must be a plain name, not a list or mapping",
                key_node.start_mark,
            )
        key = loader.construct_object(key_node)
        if not isinstance(key, collections.abc.Hashable):
            raise yaml.constructor.ConstructorError(
                None, None, "a key must be a plain name", key_node.start_mark
            )
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {quoted(key)}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


def _construct_int(loader: BoundedLoader, node: yaml.ScalarNode) -> int:
    if len(str(node.value)) > MAX_DIGITS:  # int() of 5000 digits raises; no field needs 40
        raise yaml.constructor.ConstructorError(
            None, None, f"a whole number of more than {MAX_DIGITS} digits", node.start_mark
        )
    return int(loader.construct_yaml_int(node))


BoundedLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
BoundedLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def parse_yaml(text: str, source: str) -> JsonValue:
    """The data of one YAML document, or one-line InputError `SOURCE: line N: PROBLEM`.
    Its values are to be narrowed with `isinstance` (a mission reader checks every field).

    Each call gets data of its own (a deep copy): a text read before is not parsed again
    (every agent of a rehearsal reads the one handed-out mission)."""
    try:
        return copy.deepcopy(_parse(text))
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "(yaml)"
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise InputError(f"{source}: {where}: not valid YAML: {problem}") from None
    except RecursionError:  # a guard: the depth cap comes first
        raise InputError(f"{source}: (yaml): nested too deep") from None


@functools.lru_cache(maxsize=8)
def _parse(text: str) -> JsonValue:
    return yaml.load(text, Loader=BoundedLoader)  # a SafeLoader subclass: safe


def load_yaml(path: str | Path) -> JsonValue:
    """`parse_yaml(read_text(path))`."""
    return parse_yaml(read_text(path), str(path))


__all__ = ["MAX_FILE_BYTES", "BoundedLoader", "load_yaml", "parse_yaml", "read_text"]
