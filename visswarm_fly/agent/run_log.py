"""Structured logs of one agent run: one JSON object per line, one file per run.

Every line has `t` (unix s), `mono` (monotonic s), `agent` (id) and `event`, plus the
event's own fields. Lines are flushed as written, so a killed agent leaves a complete log
up to its last event. Without a log directory the events go nowhere (tests, quick runs).
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path
from typing import TextIO

from visswarm_fly.json_value import JsonValue
from visswarm_fly.timebase import SYSTEM_CLOCK, Clock


def _plain(value: object) -> JsonValue:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return _plain(value.tolist())
    if isinstance(value, str | int | float | bool) or value is None:
        return value
    return str(value)


class RunLog:
    """`event(name, **fields)` appends a JSON line to `<log_dir>/agent-<id>-<stamp>.jsonl`."""

    def __init__(
        self, log_dir: str | Path | None, agent_id: int, clock: Clock = SYSTEM_CLOCK
    ) -> None:
        self.agent_id = agent_id
        self.clock = clock
        self.path: Path | None = None
        self._file: TextIO | None = None
        self._lock = threading.Lock()  # MAVSDK's log callback writes from its own thread
        if log_dir is not None:
            directory = Path(log_dir)
            directory.mkdir(parents=True, exist_ok=True)
            stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(clock.time()))
            self.path = directory / f"agent-{agent_id}-{stamp}.jsonl"
            self._file = self.path.open("a", encoding="utf-8")

    def event(self, name: str, **fields: object) -> None:
        if self._file is None:
            return
        clock = self.clock
        line = {"t": clock.time(), "mono": clock.monotonic(), "agent": self.agent_id,
                "event": name}
        line.update({k: _plain(v) for k, v in fields.items()})
        text = json.dumps(line, separators=(",", ":")) + "\n"
        with self._lock:
            if self._file is not None:
                self._file.write(text)
                self._file.flush()

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None
