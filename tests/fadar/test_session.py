"""Real Zenoh sessions on loopback: explicit endpoints, scouting off, a late peer still joins."""

from __future__ import annotations

import json
import threading
import time

import pytest

from tests.ports import FADAR, free_port_block
from visswarm_fly.errors import InputError
from visswarm_fly.fadar.session import ZenohSettings, build_config, loopback_settings, open_session


def test_loopback_layout() -> None:
    ground = loopback_settings(45000, 0, 3)
    assert ground.listen == ("tcp/127.0.0.1:45000",)
    assert ground.connect == tuple(f"tcp/127.0.0.1:{45000 + k}" for k in (1, 2, 3))
    agent2 = loopback_settings(45000, 2, 3)
    assert agent2.listen == ("tcp/127.0.0.1:45002",)
    assert "tcp/127.0.0.1:45002" not in agent2.connect and len(agent2.connect) == 3


def _get(config: object, key: str) -> object:
    return json.loads(config.get_json(key))  # type: ignore[attr-defined]


def test_config_defaults_to_peer_without_multicast() -> None:
    settings = ZenohSettings(listen=("tcp/127.0.0.1:45999",), connect=("tcp/1.2.3.4:1",))
    config = build_config(settings)
    assert _get(config, "mode") == "peer"
    assert _get(config, "scouting/multicast/enabled") is False
    assert _get(config, "listen/endpoints") == ["tcp/127.0.0.1:45999"]
    assert _get(config, "connect/endpoints") == ["tcp/1.2.3.4:1"]
    assert _get(config, "connect/retry")["period_max_ms"] == 1000


def test_bad_config_file_is_input_error(tmp_path) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "zenoh.json5"
    bad.write_text("{ mode: ")
    with pytest.raises(InputError, match="zenoh config"):
        build_config(ZenohSettings(config_file=str(bad)))


def test_config_file_is_the_base(tmp_path) -> None:  # type: ignore[no-untyped-def]
    good = tmp_path / "zenoh.json5"
    good.write_text('{ mode: "client", connect: { endpoints: ["tcp/10.0.0.1:7447"] } }')
    config = build_config(ZenohSettings(config_file=str(good), connect=("tcp/10.0.0.2:7447",)))
    assert _get(config, "mode") == "client"
    assert _get(config, "connect/endpoints") == ["tcp/10.0.0.1:7447", "tcp/10.0.0.2:7447"]


@pytest.mark.integration
@pytest.mark.timeout(30)
def test_a_peer_that_starts_later_is_joined() -> None:
    base = free_port_block(2, *FADAR)
    first = open_session(loopback_settings(base, 0, 1))  # connects to agent 1, not up yet
    got = threading.Event()
    try:
        first.declare_subscriber("visswarm/t/late", lambda sample: got.set())
        time.sleep(1.5)
        # The late peer only listens: the first one must reach it by retrying its connect.
        late = open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{base + 1}",)))
        try:
            deadline = time.monotonic() + 10.0
            while not got.is_set() and time.monotonic() < deadline:
                late.put("visswarm/t/late", b"x")
                time.sleep(0.05)
            assert got.is_set()
        finally:
            late.close()
    finally:
        first.close()
