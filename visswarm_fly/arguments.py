"""Command-line arguments checked up front, each class of mistake in one place.

- `OneLineParser`: argparse errors as one line (`visswarm-fly sim: error: ...`), exit 2.
- Types for `add_argument(type=...)`: bounded finite numbers (`number`), whole numbers in
  a range (`whole`), UDP/TCP ports, Zenoh endpoints, MAVSDK connection URLs.
- Paths: `output_dir` (a run or log directory: creatable, writable, not silently
  overwritten), `output_file` (a file to write: not a directory, its folder writable),
  `run_dir_name` (a mission name made safe as one path component under runs/).

Every check raises argparse.ArgumentTypeError (inside argparse) or InputError (after
parsing): one line naming the argument, the value and the problem.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from visswarm_fly.errors import InputError, one_line, quoted

DAY_S = 86_400.0


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (the usage is in --help)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(one_line(f"{self.prog}: error: {message} (see --help)") + "\n")
        raise SystemExit(2)


# --------------------------------------------------------------------------- numbers


def number(
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    above: float | None = None,
    unit: str = "",
) -> Callable[[str], float]:
    """An argparse type: a finite float, >= minimum (or > above) and <= maximum."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{quoted(text)} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{quoted(text)}: must be a finite number")
        if above is not None and not value > above:
            raise argparse.ArgumentTypeError(f"must be > {above:g}{unit}, got {value:g}")
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum:g}{unit}, got {value:g}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"must be <= {maximum:g}{unit}, got {value:g}")
        return value

    parse.__name__ = "number"  # argparse names the type in "invalid number value"
    return parse


def seconds(maximum: float = DAY_S, *, zero: bool = False) -> Callable[[str], float]:
    """An argparse type: a duration in seconds, > 0 (>= 0 with `zero`) and <= maximum."""
    if zero:
        return number(0.0, maximum, unit=" s")
    return number(None, maximum, above=0.0, unit=" s")


def whole(minimum: int, maximum: int) -> Callable[[str], int]:
    """An argparse type: a whole number in [minimum, maximum]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{quoted(text)} is not a whole number") from None
        if not minimum <= value <= maximum:
            raise argparse.ArgumentTypeError(f"must be {minimum}..{maximum}, got {quoted(value)}")
        return value

    parse.__name__ = "whole number"
    return parse


port = whole(1, 65535)


# --------------------------------------------------------------------------- network

_IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
_OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")
_HOST = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+)$")


def _host_port(text: str, what: str) -> tuple[str, int]:
    host, sep, port_text = text.rpartition(":")
    if not sep or not host or not _HOST.match(host):
        raise argparse.ArgumentTypeError(f"{quoted(text)} is not HOST:PORT ({what})")
    if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise argparse.ArgumentTypeError(f"{quoted(text)}: port must be 1..65535 ({what})")
    return host, int(port_text)


def zenoh_endpoint(text: str) -> str:
    """An argparse type: a Zenoh endpoint PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447."""
    protocol, sep, rest = text.partition("/")
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    if not sep or not address:
        raise argparse.ArgumentTypeError(
            f"{quoted(text)} is not a Zenoh endpoint such as tcp/127.0.0.1:7447"
        )
    if protocol in _IP_PROTOCOLS:
        _host_port(address, "a Zenoh endpoint such as tcp/127.0.0.1:7447")
    elif protocol not in _OTHER_PROTOCOLS:
        known = ", ".join(_IP_PROTOCOLS + _OTHER_PROTOCOLS)
        raise argparse.ArgumentTypeError(f"{quoted(text)}: protocol must be one of {known}")
    return text


zenoh_endpoint.__name__ = "Zenoh endpoint"

_MAVSDK_SCHEMES = ("udpin", "udpout", "udp", "tcpin", "tcpout", "tcp", "serial")


def mavsdk_url(text: str) -> str:
    """An argparse type: a MAVSDK connection URL, e.g. udpin://0.0.0.0:14540."""
    scheme, sep, rest = text.partition("://")
    if not sep or scheme not in _MAVSDK_SCHEMES:
        raise argparse.ArgumentTypeError(
            f"{quoted(text)} is not a MAVSDK URL such as udpin://0.0.0.0:14540 "
            f"(schemes: {', '.join(_MAVSDK_SCHEMES)})"
        )
    if scheme == "serial":
        device = rest.split(":", 1)[0]
        if not device:
            raise argparse.ArgumentTypeError(f"{quoted(text)}: serial://DEVICE[:BAUD]")
        return text
    what = "a MAVSDK URL such as udpin://0.0.0.0:14540"
    _host_port(rest if not rest.startswith(":") else "0.0.0.0" + rest, what)  # udp://:14540
    return text


mavsdk_url.__name__ = "MAVSDK URL"


def zenoh_problem(error: BaseException) -> str:
    """The one useful sentence of a Zenoh error (its text carries Rust source paths)."""
    text = str(error)
    found = re.search(r'msg: "(.*?)"(, location: Some\(Location \{ line: (\d+))?', text)
    if found:
        where = f" (line {found.group(3)})" if found.group(3) else ""
        text = found.group(1) + where
    text = re.sub(r" at /\S+\.rs:\d+\.?", "", text)
    return one_line(text, 200)


def check_zenoh_config(path: str | None) -> None:
    """A `--zenoh-config` file that Zenoh can read, else InputError of one line."""
    if path is None:
        return
    file = Path(path)
    if not file.is_file():
        raise InputError(f"{file}: --zenoh-config: no such file")
    import zenoh

    try:
        zenoh.Config.from_file(str(file))
    except Exception as error:  # zenoh raises its ZError with the parse problem
        raise InputError(f"{file}: --zenoh-config: {zenoh_problem(error)}") from None


# --------------------------------------------------------------------------- paths


def _problem_of_dir(path: Path) -> str | None:
    """Why files cannot be made in `path` (created if missing), or None."""
    if path.exists() and not path.is_dir():
        return "exists and is not a directory"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return f"cannot create: {error.strerror or error}"
    if not os.access(path, os.W_OK | os.X_OK):
        return "is not writable"
    return None


def output_dir(path: Path | str, flag: str, *, force: bool = False) -> Path:
    """A directory to write a run or logs into, created if missing.

    InputError when it cannot be created or written, and (unless `force`) when it already
    holds a run: a run directory is never overwritten silently.
    """
    if str(path) == "" or "\0" in str(path):  # Path("") would be "." (here)
        raise InputError(f"{quoted(str(path))}: {flag}: not a directory name")
    directory = Path(path)
    if directory.exists() and directory.is_dir() and not force and (
        directory / "summary.json"
    ).exists():
        raise InputError(
            f"{directory}: {flag}: holds a run already (give --force to overwrite it)"
        )
    problem = _problem_of_dir(directory)
    if problem:
        raise InputError(f"{quoted(str(directory), 120)}: {flag}: {problem}")
    return directory


def output_file(path: Path | str, flag: str, *, create_parent: bool = False) -> Path:
    """A file to write: not a directory, in a folder that exists (or is made) and is writable."""
    file = Path(path)
    if str(path) == "" or "\0" in str(path):
        raise InputError(f"{quoted(str(path))}: {flag}: not a file name")
    if file.is_dir():
        raise InputError(f"{file}: {flag}: is a directory")
    parent = file.parent
    if not parent.is_dir():
        if not create_parent:
            raise InputError(f"{file}: {flag}: folder {parent} does not exist")
        problem = _problem_of_dir(parent)
        if problem:
            raise InputError(f"{file}: {flag}: folder {parent} {problem}")
    if not os.access(parent, os.W_OK | os.X_OK) or (file.exists() and not os.access(file, os.W_OK)):
        raise InputError(f"{file}: {flag}: is not writable")
    return file


_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def run_dir_name(name: str, limit: int = 64) -> str:
    """A mission name as one safe path component: no separators, no `..`, no control
    characters, at most `limit` characters ("mission" when nothing is left)."""
    safe = _UNSAFE.sub("_", name).strip("._-")[:limit]
    return safe or "mission"


def fresh_run_dir(parent: Path, name: str, stamp: str) -> Path:
    """`parent/<name>-<stamp>`, or with -2, -3, ... when that exists (never reused)."""
    base = f"{run_dir_name(name)}-{stamp}"
    candidate = parent / base
    k = 2
    while candidate.exists():
        candidate = parent / f"{base}-{k}"
        k += 1
    return candidate
