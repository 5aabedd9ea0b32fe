"""Test helper: the logs a flight leaves must hold no Python traceback.

`assert_no_traceback(run_dir)` reads every text log under the run directory (the station's
`ground.log`, the demo's `logs/*.log` with each process's output, the agents' JSON logs)
and fails with the first traceback found, quoted with its file.
"""

from __future__ import annotations

from pathlib import Path

LOG_SUFFIXES = (".log", ".jsonl", ".txt")


def tracebacks(run_dir: Path) -> list[str]:
    """'FILE: first lines of the traceback' for every log under `run_dir` that has one."""
    found = []
    for path in sorted(Path(run_dir).rglob("*")):
        if not path.is_file() or path.suffix not in LOG_SUFFIXES:
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        at = text.find("Traceback")
        if at >= 0:
            found.append(f"{path}: {text[at : at + 1500]}")
    return found


def assert_no_traceback(run_dir: Path) -> None:
    found = tracebacks(run_dir)
    assert not found, "\n\n".join(found)
