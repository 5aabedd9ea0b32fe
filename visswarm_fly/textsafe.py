"""Text from a peer or a file, made safe to show on a terminal, in a log or on a page (pure).

A terminal obeys the control characters in what it prints: ESC (0x1b) starts an ANSI
sequence that moves the cursor, erases or conceals text, recolours it or sets the window
title; a C1 CSI (0x9b) does what ESC [ does; CR, BS and LF overwrite a line or start a
new one. Unicode's bidirectional overrides and isolates reorder what is shown, and its
line and paragraph separators break lines in some viewers. A lone surrogate cannot be
written as UTF-8 at all (printing it raises). Any of these in an agent's free text would
let it repaint another agent's row or hide its own failsafe.

`first_unsafe` finds such a character (the decoders refuse a text field that has one);
`printable` shows each as a visible escape (`\\x1b`, `\\n`, `\\u202e`) and leaves every other
character, backslashes and non-ASCII letters included, as it is: every output that shows
text from elsewhere passes it through `printable`, so that a string that did get in (an
older peer, a local file) can never emit a control sequence.
"""

from __future__ import annotations

import re

# C0, DEL, C1; surrogates; ALM, LRM, RLM; line/paragraph separators, bidi embeddings and
# overrides (U+2028..U+202E); bidi isolates (U+2066..U+2069).
_UNSAFE = re.compile(
    "[\x00-\x1f\x7f-\x9f\ud800-\udfff\u061c\u200e\u200f\u2028-\u202e\u2066-\u2069]"
)
# In a document (a mission's YAML text, never shown as it is): the control characters but
# TAB, LF, CR and NEL, and lone surrogates (YAML refuses them all too).
_UNSAFE_IN_DOCUMENT = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x84\x86-\x9f\ud800-\udfff]")


def first_unsafe(text: str, document: bool = False) -> str | None:
    """The first character of `text` a terminal could act on, or None. With `document`,
    only what YAML refuses too (TAB, LF, CR, NEL and Unicode's separators are allowed)."""
    found = (_UNSAFE_IN_DOCUMENT if document else _UNSAFE).search(text)
    return None if found is None else found.group()


_SHORT = {"\t": "\\t", "\n": "\\n", "\r": "\\r"}


def _escape(match: re.Match[str]) -> str:
    char = match.group()
    code = ord(char)
    if char in _SHORT:
        return _SHORT[char]
    return f"\\x{code:02x}" if code <= 0xFF else f"\\u{code:04x}"


def printable(text: str) -> str:
    """`text` on one line with each unsafe character as a visible escape ("\\x1b[2J" for
    ESC [2J); text without one comes back unchanged."""
    return _UNSAFE.sub(_escape, text)


def code_point(char: str) -> str:
    """A character's name as a detail shows it: "U+001B"."""
    return f"U+{ord(char):04X}"


__all__ = ["code_point", "first_unsafe", "printable"]
