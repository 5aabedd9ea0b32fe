"""A key directory for the security tests: CA, ground, agents 1..3 (made once per module)."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import pytest

from visswarm_fly.security.keydir import KeyDir, init_keydir

NOW = dt.datetime(2026, 6, 1, 12, 0, tzinfo=dt.UTC)


@pytest.fixture(scope="module")
def keydir(tmp_path_factory: pytest.TempPathFactory) -> KeyDir:
    path: Path = tmp_path_factory.mktemp("keys")
    return init_keydir(path, [1, 2, 3], ["127.0.0.1", "localhost"], NOW, 365)
