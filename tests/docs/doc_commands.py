"""The `visswarm-fly ...` command lines of README.md and docs/*.md, as a reader would type them."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
_PREFIXES = (".venv/bin/visswarm-fly ", "visswarm-fly ")


def doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def commands_in(text: str) -> list[str]:
    """Every command line of the code blocks that starts with visswarm-fly (backslash
    continuations joined, a trailing `# comment` and the `.venv/bin/` prefix dropped)."""
    found: list[str] = []
    for match in _BLOCK.finditer(text):
        if match.group(1) not in ("", "sh", "bash", "shell", "console"):
            continue
        joined = re.sub(r"\\\n\s*", " ", match.group(2))
        for line in joined.splitlines():
            line = re.sub(r"\s+#.*$", "", line.strip())
            for prefix in _PREFIXES:
                if line.startswith(prefix):
                    found.append("visswarm-fly " + " ".join(line[len(prefix):].split()))
    return found


def all_doc_commands() -> list[tuple[str, str]]:
    """(file relative to the repository, command) in document order."""
    return [
        (str(path.relative_to(ROOT)), command)
        for path in doc_files()
        for command in commands_in(path.read_text(encoding="utf-8"))
    ]
