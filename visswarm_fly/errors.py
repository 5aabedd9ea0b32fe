"""The one error type for bad user input (a bad file, field or argument).

The command line turns it into one line on stderr and exit status 2; everything else
that goes wrong is a bug or a runtime failure and keeps its traceback.
"""

from __future__ import annotations

import reprlib

MESSAGE_LIMIT = 300  # characters of the one line a bad input gets on stderr
VALUE_LIMIT = 60  # characters of a user's value quoted inside such a line


class InputError(ValueError):
    """Bad input from a user: the message names the file, the field and the problem."""


def one_line(message: str, limit: int = MESSAGE_LIMIT) -> str:
    """`message` as one line of at most `limit` characters (newlines folded, tail cut)."""
    text = " ".join(str(message).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def quoted(value: object, limit: int = VALUE_LIMIT) -> str:
    """A bounded `repr(value)` of at most `limit` characters, for quoting a user's value.

    Containers are cut to their first items and a few levels (`reprlib`): an alias bomb's
    full repr would be gigabytes.
    """
    short = reprlib.Repr()
    short.maxlevel = 3
    short.maxstring = limit
    short.maxother = limit
    short.maxlong = 40
    try:
        text = short.repr(value)
    except Exception:  # a value whose repr fails still gets a message
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."
