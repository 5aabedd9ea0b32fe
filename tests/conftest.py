"""Test-wide settings: hypothesis runs derandomized in CI so a red build reproduces."""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci" if os.environ.get("CI") else "dev")


import datetime as _dt  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def swarm_keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A key directory (CA, ground, agents 1..6; 127.0.0.1 and localhost) made once per
    test session, for tests that run real nodes secured (`--keys`). Never revoke in it."""
    from visswarm_fly.security.keydir import DEFAULT_HOSTS, init_keydir

    path: Path = tmp_path_factory.mktemp("swarm-keys")
    init_keydir(path, range(1, 7), DEFAULT_HOSTS, _dt.datetime.now(_dt.UTC), 30)
    return path
