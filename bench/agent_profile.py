"""Where an onboard agent's CPU and memory go: helpers for the benches, and a memory table.

    .venv/bin/python bench/agent_profile.py

prints the resident memory (RSS, MB) each part of the agent adds at import, each measured in
a fresh interpreter (numpy first where the part needs it): the interpreter, numpy, numba
(with llvmlite's native library), MAVSDK's native library, Zenoh, and the agent's own
modules on top. `bench_companion.py` uses the helpers below on running agents: CPU by
thread (`/proc/<pid>/task/*/stat`, user + system) and RSS by mapping (`/proc/<pid>/smaps`:
each shared library's resident pages, and the anonymous memory, heap and thread stacks).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")

# (label, modules imported in order; the RSS added by the last one is the part's)
PARTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("numpy", ("numpy",)),
    ("llvmlite's native library (llvmlite.binding)", ("numpy", "llvmlite.binding")),
    ("numba, on top of llvmlite.binding", ("numpy", "llvmlite.binding", "numba")),
    ("MAVSDK (libcmavsdk.so + telemetry plugin)", ("numpy", "mavsdk.plugins.telemetry")),
    ("Zenoh (eclipse-zenoh)", ("numpy", "zenoh")),
    ("visswarm_fly.core (params, kernels), numba loaded", ("numpy", "numba",
                                                           "visswarm_fly.core.params")),
    ("the agent's own modules (agent.agent), all above loaded",
     ("numpy", "numba", "mavsdk.plugins.telemetry", "zenoh", "visswarm_fly.core.params",
      "visswarm_fly.agent.agent")),
)

_PROBE = """
import importlib, sys
def rss():
    for line in open('/proc/self/status'):
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
base = rss()
for name in sys.argv[1:-1]:
    importlib.import_module(name)
before = rss()
importlib.import_module(sys.argv[-1])
print(base, before, rss())
"""


def thread_cpu(pid: int) -> dict[int, tuple[str, float]]:
    """Each thread of `pid`: tid -> (name, CPU s so far, user + system)."""
    out: dict[int, tuple[str, float]] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
        except OSError:  # the thread ended meanwhile
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat.rsplit(")", 1)[1].split()
        out[int(task.name)] = (name, (int(fields[11]) + int(fields[12])) / CLOCK_TICKS)
    return out


def cpu_by_thread_name(
    pid: int, before: dict[int, tuple[str, float]], after: dict[int, tuple[str, float]]
) -> dict[str, tuple[int, float]]:
    """CPU s used between two `thread_cpu` samples, by thread name: name -> (threads, s).
    The main thread (tid == pid: the asyncio loop and every Python callback it runs) is
    "main"; threads that ended in between are missed."""
    groups: dict[str, list[float]] = defaultdict(list)
    for tid, (name, cpu) in after.items():
        label = "main" if tid == pid else name
        groups[label].append(cpu - before.get(tid, (name, 0.0))[1])
    return {k: (len(v), sum(v)) for k, v in groups.items()}


def rss_by_mapping(pid: int) -> dict[str, float]:
    """Resident MB of `pid` by mapping: each file's basename ("libcmavsdk.so", ...), or
    "[anon]" (malloc arenas, thread stacks, numba's and Python's objects), "[heap]", ..."""
    totals: dict[str, float] = defaultdict(float)
    label = "[anon]"
    for line in Path(f"/proc/{pid}/smaps").read_text().splitlines():
        head = line.split(maxsplit=5)
        if len(head) >= 5 and "-" in head[0] and not head[0].endswith(":"):
            label = os.path.basename(head[5]) if len(head) == 6 else "[anon]"
            if len(head) == 6 and head[5].startswith("["):
                label = head[5] if not head[5].startswith("[stack") else "[stack]"
        elif line.startswith("Rss:"):
            totals[label] += int(line.split()[1]) / 1024.0
    return dict(totals)


def import_rss(modules: tuple[str, ...]) -> tuple[float, float, float]:
    """(interpreter, before the last module, after it) RSS MB in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", _PROBE, *modules], capture_output=True,
                         text=True, check=True).stdout.split()
    return float(out[0]), float(out[1]), float(out[2])


def main() -> int:
    print(
        f"resident memory added at import (MB, fresh interpreter each; load "
        f"{os.getloadavg()[0]:.1f})"
    )
    for label, modules in PARTS:
        base, before, after = import_rss(modules)
        print(
            f"  {label:<58} +{after - before:6.1f}  (total {after:6.1f}; bare "
            f"interpreter {base:.1f})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
