"""The replay page: one self-contained HTML file (three.js, the viewer and the data inline).

Nothing is fetched at run time (no CDN, no second file): the page opens from a field
laptop's disk without a network. The bundled three.js is the npm package's module build
with its OrbitControls, bundled into one minified script (assets/VENDOR.md says how and
which version).
"""

from __future__ import annotations

import json
import re
import time
from importlib import resources
from pathlib import Path

from visswarm_fly import __version__
from visswarm_fly.view.payload import payload
from visswarm_fly.view.replay import Replay

THREE_VERSION = "0.187.0"  # the npm package bundled as assets/three.min.js
_MARKER = re.compile(r"__[A-Z_]+?__")


def asset(name: str) -> str:
    """The text of one of the package's page assets."""
    return (resources.files("visswarm_fly.view") / "assets" / name).read_text(encoding="utf-8")


def _script_safe(text: str) -> str:
    """JSON that cannot end its <script> element early (every '<' escaped)."""
    return text.replace("<", "\\u003c")


def _html_text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def replay_page(replay: Replay) -> str:
    """The HTML of the replay page of `replay`."""
    data = _script_safe(json.dumps(payload(replay), separators=(",", ":"), allow_nan=False))
    parts = {
        "__TITLE__": _html_text(replay.title),
        "__VERSION__": __version__,
        "__THREE_VERSION__": THREE_VERSION.split(".")[1],
        "__GENERATED__": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "__CSS__": asset("viewer.css"),
        "__DATA__": data,
        "__THREE__": asset("three.min.js"),
        "__WORLD__": asset("world.js"),
        "__VIEWER__": asset("viewer.js"),
    }
    # One pass over the template: no inserted text (a title, the data) is searched again.
    return _MARKER.sub(lambda match: parts[match.group(0)], asset("page.html"))


def write_page(replay: Replay, out: Path) -> int:
    """Write the replay page to `out`; its size in bytes."""
    text = replay_page(replay)
    Path(out).write_text(text, encoding="utf-8")
    return len(text.encode("utf-8"))


__all__ = ["THREE_VERSION", "asset", "replay_page", "write_page"]
