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
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def swarm_keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The master copy of a key directory (CA, ground, agents 1..6; 127.0.0.1 and
    localhost) made once per test session, for nodes played in the test's own process
    (`load_node`). A real node (`--keys`) refuses it: give it `node_keys(NODE)`. Never
    revoke in it."""
    from visswarm_fly.security.keydir import DEFAULT_HOSTS, init_keydir

    path: Path = tmp_path_factory.mktemp("swarm-keys")
    init_keydir(path, range(1, 7), DEFAULT_HOSTS, _dt.datetime.now(_dt.UTC), 30)
    return path


@pytest.fixture(scope="session")
def node_keys(swarm_keys: Path, tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """Node NODE's own key directory (`keys export` of `swarm_keys`: its key only), made
    once per session: what a real node runs on with `--keys`."""
    from visswarm_fly.security.node import export_node

    made: dict[str, Path] = {}

    def of(node: str) -> Path:
        if node not in made:
            out = tmp_path_factory.mktemp(f"keys-{node}") / node
            made[node] = export_node(swarm_keys, node, out).path
        return made[node]

    return of
