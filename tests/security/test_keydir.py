"""The key directory and the `keys` command: layout, names, modes, refusals."""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
import stat
from pathlib import Path

import pytest
from cryptography import x509

from visswarm_fly.cli import main
from visswarm_fly.errors import InputError
from visswarm_fly.security.keydir import (
    KeyDir,
    common_name,
    load_certificate,
    load_private_key,
    node_of,
    transport_name,
)
from visswarm_fly.security.keyring import load_keyring


def real_now() -> dt.datetime:
    """The CLI issues certificates at the real time."""
    return dt.datetime.now(dt.UTC)


def keys(*argv: str) -> int:
    return main(["keys", *argv])


def test_init_writes_the_contract_layout_with_private_keys_0600(tmp_path: Path) -> None:
    assert keys("init", str(tmp_path / "k"), "--agents", "3") == 0
    names = sorted(p.name for p in (tmp_path / "k").iterdir())
    assert names == sorted(
        ["ca.pem", "ca.key", "ground.pem", "ground.key"]
        + [f"agent-{k}.{ext}" for k in (1, 2, 3) for ext in ("pem", "key")]
    )
    for path in (tmp_path / "k").glob("*.key"):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    kd = KeyDir(tmp_path / "k")
    assert kd.nodes() == ("ground", "agent-1", "agent-2", "agent-3")
    for node in kd.nodes():
        cert = load_certificate(kd.cert(node))
        assert node_of(common_name(cert)) == (node, cert.serial_number)  # NODE.SERIAL
        cert.verify_directly_issued_by(load_certificate(kd.ca_cert))
        # the node's private key belongs to its certificate
        assert load_private_key(kd.key(node)).public_key() == cert.public_key()


def test_sparse_ids_and_hosts_go_into_the_certificates(tmp_path: Path) -> None:
    directory = tmp_path / "k"
    hosts = ("--host", "10.0.0.5", "--host", "uav")
    assert keys("init", str(directory), "--ids", "7,1,3", *hosts) == 0
    kd = KeyDir(directory)
    assert kd.nodes() == ("ground", "agent-1", "agent-3", "agent-7")
    san = load_certificate(kd.cert("agent-7")).extensions.get_extension_for_class(
        x509.SubjectAlternativeName
    )
    assert san.value.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address("10.0.0.5")]
    assert san.value.get_values_for_type(x509.DNSName) == ["uav"]


def test_default_hosts_are_loopback(keydir: KeyDir) -> None:
    san = load_certificate(keydir.cert("ground")).extensions.get_extension_for_class(
        x509.SubjectAlternativeName
    )
    assert san.value.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address("127.0.0.1")]
    assert san.value.get_values_for_type(x509.DNSName) == ["localhost"]


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o644])
def test_a_key_others_may_read_is_refused(tmp_path: Path, mode: int) -> None:
    assert keys("init", str(tmp_path / "k"), "--agents", "1") == 0
    key = tmp_path / "k" / "agent-1.key"
    key.chmod(mode)
    with pytest.raises(InputError, match=r"agent-1.key: private key: mode .* lets others read"):
        load_private_key(key)
    config = ["zenoh-config", str(tmp_path / "k"), "--node", "agent-1"]
    assert keys(*config, "--listen", "tls/127.0.0.1:7448") == 2


def test_error_lines_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    directory = str(tmp_path / "k")
    cases = [
        ("init", directory, "--ids", "1,x"),
        ("init", directory, "--ids", "256"),
        ("init", directory, "--agents", "0"),
        ("init", directory, "--agents", "2", "--host", "not a host"),
        ("init", directory, "--agents", "2", "--days", "0"),
    ]
    for argv in cases:
        assert keys(*argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("visswarm-fly keys: "), err
    assert keys("init", directory, "--agents", "2") == 0
    capsys.readouterr()
    more = [
        ("init", directory, "--agents", "2"),  # a CA exists already
        ("add", directory, "--ids", "2"),  # agent-2 exists already
        ("revoke", directory, "--ids", "9"),  # no such agent
        ("revoke", directory),  # nothing named
        ("zenoh-config", directory, "--node", "agent-9", "--listen", "tls/127.0.0.1:1"),
        ("zenoh-config", directory, "--node", "pilot", "--listen", "tls/127.0.0.1:1"),
        ("zenoh-config", directory, "--node", "agent-1", "--listen", "tcp/127.0.0.1:1"),
        ("zenoh-config", directory, "--node", "agent-1", "--connect", "tls/nohost"),
        ("zenoh-config", directory, "--node", "agent-1", "--swarm", "a/b"),
    ]
    for argv in more:
        assert keys(*argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("visswarm-fly keys: "), err


def test_add_then_revoke_then_reissue(tmp_path: Path) -> None:
    directory = tmp_path / "k"
    kd = KeyDir(directory)
    assert keys("init", str(directory), "--agents", "2") == 0
    assert keys("add", str(directory), "--ids", "5") == 0
    assert kd.nodes() == ("ground", "agent-1", "agent-2", "agent-5")
    old_serial = load_certificate(kd.cert("agent-2")).serial_number
    assert keys("revoke", str(directory), "--ids", "2") == 0
    assert load_keyring(kd, real_now()).revoked == {"agent-2"}
    assert keys("add", str(directory), "--ids", "2") == 0  # rotation: a new key for agent 2
    assert load_certificate(kd.cert("agent-2")).serial_number != old_serial
    assert stat.S_IMODE(kd.key("agent-2").stat().st_mode) == 0o600
    assert load_keyring(kd, real_now()).revoked == frozenset()


def test_keys_add_needs_the_ca_key(tmp_path: Path) -> None:
    directory = tmp_path / "k"
    assert keys("init", str(directory), "--agents", "1") == 0
    (directory / "ca.key").unlink()
    assert keys("add", str(directory), "--ids", "2") == 2
    assert keys("revoke", str(directory), "--ids", "1") == 2


def test_a_router_key_and_its_config(tmp_path: Path) -> None:
    directory = tmp_path / "k"
    assert keys("init", str(directory), "--agents", "1", "--router") == 0
    assert KeyDir(directory).nodes() == ("ground", "router", "agent-1")
    out = tmp_path / "router.json5"
    argv = ["zenoh-config", str(directory), "--node", "router", "-o", str(out)]
    assert keys(*argv, "--listen", "tls/127.0.0.1:7447") == 0
    config = json.loads(out.read_text().split("\n", 3)[3])  # after the 3 comment lines
    assert config["mode"] == "router"
    serial = load_certificate(KeyDir(directory).cert("router")).serial_number
    router = transport_name("router", serial)
    assert {"id": "router", "cert_common_names": [router]} in config["access_control"]["subjects"]
    assert keys("add", str(directory)) == 2  # neither --ids nor --router
