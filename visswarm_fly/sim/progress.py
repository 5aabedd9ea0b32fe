"""Progress of a simulation on a terminal: a one-line bar with sim time and real-time factor.

Drawn on stdout only when stdout is a terminal, redrawn at most every 0.2 s of wall time;
when stdout is piped or redirected nothing is drawn (the command prints its one summary
line either way).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

_WIDTH = 30  # characters of the bar
_REDRAW_EVERY = 0.2  # s of wall time


class ProgressBar:
    """Callable `(sim_time_s, duration_s)`; `finish()` clears the line."""

    def __init__(
        self, label: str, stream: TextIO | None = None, enabled: bool | None = None
    ) -> None:
        self.stream = stream or sys.stdout
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.label = label
        self.started = time.perf_counter()
        self._last_draw = 0.0
        self._drawn = False

    def __call__(self, sim_time: float, duration: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last_draw < _REDRAW_EVERY:
            return
        self._last_draw = now
        wall = now - self.started
        fraction = min(max(sim_time / duration, 0.0), 1.0) if duration > 0 else 1.0
        filled = round(fraction * _WIDTH)
        factor = sim_time / wall if wall > 0 else 0.0
        bar = "#" * filled + "-" * (_WIDTH - filled)
        self.stream.write(
            f"\r{self.label} [{bar}] {sim_time:7.1f}/{duration:.0f} s  {factor:6.1f}x real time"
        )
        self.stream.flush()
        self._drawn = True

    def finish(self) -> None:
        """Clear the bar so the summary line starts on a clean line."""
        if self.enabled and self._drawn:
            self.stream.write("\r\033[K")
            self.stream.flush()
