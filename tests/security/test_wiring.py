"""`--keys` over a Zenoh config file: the file's own (tls/) listen endpoints are kept."""

from __future__ import annotations

import json
from pathlib import Path

from visswarm_fly.fadar.session import ZenohSettings, build_config
from visswarm_fly.security.node import load_node
from visswarm_fly.security.zenoh_config import config_text, node_config


def test_keys_over_a_config_file_keep_its_listen_endpoints(
    tmp_path: Path, swarm_keys: Path
) -> None:
    path = tmp_path / "agent-2.json5"
    config = node_config(load_node(swarm_keys, "agent-2").keydir, "agent-2",
                         ["tls/127.0.0.1:47102"], ["tls/127.0.0.1:47100"])
    path.write_text(config_text(config, "agent-2"))
    node = load_node(swarm_keys, "agent-2")
    built = build_config(node.zenoh_settings(ZenohSettings(config_file=str(path))))
    assert json.loads(built.get_json("listen/endpoints")) == ["tls/127.0.0.1:47102"]
    assert json.loads(built.get_json("transport/link/protocols")) == ["tls"]
    given = build_config(node.zenoh_settings(ZenohSettings(
        config_file=str(path), listen=("tcp/127.0.0.1:47103",))))
    assert json.loads(given.get_json("listen/endpoints")) == ["tls/127.0.0.1:47103"]
    plain = build_config(node.zenoh_settings(ZenohSettings(connect=("tcp/127.0.0.1:1",))))
    assert json.loads(plain.get_json("listen/endpoints")) == []
