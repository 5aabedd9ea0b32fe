"""One run of a sweep, in a worker process (a local process or a Dask worker).

`run_one` is what an engine calls: it skips a finished run (its summary.json is there and
says the run was not interrupted), else clears what an interrupted attempt left, runs the
mission (no plots unless asked), and returns the run's figures, computed where the run
directory is. Nothing a run raises escapes: it comes back as the result's `error`.

Numba: the first run in a process first flies its mission for two control ticks into a
temporary directory, so that the kernels are loaded from numba's on-disk cache (or
compiled, once) before any run is timed, and the process's numba thread pool is limited
to one thread: the engine runs one process per core, so more would oversubscribe them.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from visswarm_fly.errors import one_line
from visswarm_fly.json_value import JsonObject, JsonValue
from visswarm_fly.mission.schema import Mission

_WARM = False  # this process has flown its warm-up
_STOPPING = False  # Ctrl-C reached this process: the runs still queued here do not start


def stop_on_interrupt() -> None:
    """Install the SIGINT handler of a local worker: note the stop, raise nothing (a run
    in progress has the simulator's own handler and ends at its next tick)."""

    def note(signum: int, frame: object) -> None:
        global _STOPPING
        _STOPPING = True

    signal.signal(signal.SIGINT, note)


@dataclass(frozen=True)
class Task:
    """What a worker needs for one run (plain data: it is pickled to the worker)."""

    run_id: str
    out_dir: str  # the run directory (on a filesystem the worker shares with the caller)
    data: JsonObject  # the run's mission mapping
    agents: int | None
    source: str  # the base mission file, for messages
    settings: dict[str, JsonValue]  # dotted key -> value of the varied keys
    seed: int
    plots: bool = False


@dataclass(frozen=True)
class Result:
    """What came back from one run."""

    run_id: str
    figures: dict[str, JsonValue] = field(default_factory=dict)
    ran: bool = False  # False: it was finished already (resumed)
    error: str | None = None
    seconds: float = 0.0  # wall-clock time in the worker
    pid: int = 0


def one_numba_thread() -> None:
    """NUMBA_NUM_THREADS=1 for a process that has not loaded numba yet, and numba's
    parallel regions limited to one thread either way."""
    os.environ["NUMBA_NUM_THREADS"] = "1"
    import numba

    numba.set_num_threads(1)


def is_finished(run_dir: Path) -> bool:
    """The run directory holds a summary of a run that was not interrupted."""
    try:
        summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(summary, dict) and not summary.get("interrupted", False)


def _warm_up(mission: Mission) -> None:
    global _WARM
    if _WARM:
        return
    from visswarm_fly.mission.loader import replace_sim
    from visswarm_fly.sim.runner import Simulation

    one_numba_thread()
    short = replace_sim(mission, duration=2.0 / mission.sim.control_hz)
    with tempfile.TemporaryDirectory(prefix="visswarm-warm-") as scratch:
        Simulation(short, scratch, plots=False).run()
    _WARM = True


def run_one(task: Task) -> Result:
    """Run `task` unless its directory is finished; its figures either way."""
    from visswarm_fly.sim.runner import Simulation
    from visswarm_fly.sweep.figures import run_figures
    from visswarm_fly.sweep.plan import build_mission

    global _STOPPING
    started = time.monotonic()
    run_dir = Path(task.out_dir)
    ran = False
    if _STOPPING:
        return Result(task.run_id, error="interrupted", pid=os.getpid())
    try:
        mission = build_mission(task.data, task.agents, task.source)
        if not is_finished(run_dir):
            _warm_up(mission)
            if run_dir.exists():
                shutil.rmtree(run_dir)  # what an interrupted attempt left
            run_dir.mkdir(parents=True)
            (run_dir / "settings.json").write_text(
                json.dumps({"settings": task.settings, "seed": task.seed}, indent=2) + "\n",
                encoding="utf-8",
            )
            outcome = Simulation(mission, run_dir, plots=task.plots).run()
            ran = True
            if outcome.interrupted:
                _STOPPING = True
                raise KeyboardInterrupt
        figures = run_figures(run_dir, mission)
    except KeyboardInterrupt:
        return Result(task.run_id, ran=ran, error="interrupted", pid=os.getpid())
    except Exception as error:
        problem = one_line(f"{type(error).__name__}: {error}")
        return Result(task.run_id, ran=ran, error=problem, pid=os.getpid())
    return Result(
        task.run_id, figures=figures, ran=ran, seconds=time.monotonic() - started,
        pid=os.getpid(),
    )


__all__ = ["Result", "Task", "is_finished", "one_numba_thread", "run_one", "stop_on_interrupt"]
