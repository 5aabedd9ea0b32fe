"""The keyring: certificates checked against the CA, revocation applied and never undone."""

from __future__ import annotations

import datetime as dt
import shutil
from pathlib import Path

import pytest

from visswarm_fly.errors import InputError
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security.keydir import KeyDir, init_keydir
from visswarm_fly.security.keyring import load_keyring, revoke

from .conftest import NOW


def copy(keydir: KeyDir, tmp_path: Path) -> KeyDir:
    target = tmp_path / "copy"
    shutil.copytree(keydir.path, target)
    return KeyDir(target)


def test_every_node_is_in_the_keyring(keydir: KeyDir) -> None:
    keyring = load_keyring(keydir, NOW)
    assert set(keyring.keys) == {"ground", "agent-1", "agent-2", "agent-3"}
    assert keyring.revoked == frozenset()
    keyring.signer_key("agent-2")
    with pytest.raises(MessageError) as caught:
        keyring.signer_key("agent-9")
    assert caught.value.reason == "unknown_signer"


def test_a_certificate_from_another_ca_is_refused(keydir: KeyDir, tmp_path: Path) -> None:
    other = init_keydir(tmp_path / "other", [2], ["127.0.0.1"], NOW, 365)
    mine = copy(keydir, tmp_path)
    shutil.copy(other.cert("agent-2"), mine.cert("agent-2"))
    with pytest.raises(InputError, match=r"agent-2.pem: not issued by the swarm CA"):
        load_keyring(mine, NOW)


def test_a_certificate_under_another_name_is_refused(keydir: KeyDir, tmp_path: Path) -> None:
    mine = copy(keydir, tmp_path)
    shutil.copy(mine.cert("agent-2"), mine.cert("ground"))  # agent-2 posing as the ground
    with pytest.raises(InputError, match=r"ground.pem: common name 'agent-2\.[0-9a-f]+' is agent"):
        load_keyring(mine, NOW)


def test_an_expired_certificate_is_refused(keydir: KeyDir) -> None:
    with pytest.raises(InputError, match=r"ca.pem: valid .* not now"):
        load_keyring(keydir, NOW + dt.timedelta(days=400))


def test_revocation_and_its_hand_out(keydir: KeyDir, tmp_path: Path) -> None:
    mine = copy(keydir, tmp_path)
    before = load_keyring(mine, NOW)  # what a drone loaded before the revocation
    first = revoke(mine, ["agent-2"], NOW)
    after = load_keyring(mine, NOW)
    assert after.revoked == {"agent-2"} and first.number == 0
    with pytest.raises(MessageError) as caught:
        after.signer_key("agent-2")
    assert caught.value.reason == "revoked"
    # the ground station hands the list to a drone that loaded its keyring before
    crl_0 = mine.revocation_list.read_bytes()
    handed = before.with_revocation_list(crl_0)
    assert handed.revoked == {"agent-2"}
    # a second revocation (list 1) revokes both; replaying list 0 afterwards changes nothing
    revoke(mine, ["agent-3"], NOW)
    newer = handed.with_revocation_list(mine.revocation_list.read_bytes())
    assert newer.revoked == {"agent-2", "agent-3"}
    assert newer.with_revocation_list(crl_0).revoked == {"agent-2", "agent-3"}
    assert newer.keys == before.keys  # a hand-out never adds or swaps a key


def test_a_revocation_list_not_from_the_ca_is_refused(keydir: KeyDir, tmp_path: Path) -> None:
    other = init_keydir(tmp_path / "other", [1], ["127.0.0.1"], NOW, 365)
    revoke(other, ["agent-1"], NOW)
    keyring = load_keyring(keydir, NOW)
    with pytest.raises(MessageError, match="not signed by the swarm CA") as caught:
        keyring.with_revocation_list(other.revocation_list.read_bytes())
    assert caught.value.reason == "bad_signature"
    with pytest.raises(MessageError, match="not a revocation list") as caught:
        keyring.with_revocation_list(b"-----BEGIN X509 CRL-----\nAAAA\n-----END X509 CRL-----\n")
    assert caught.value.reason == "undecodable"
    mine = copy(keydir, tmp_path)
    shutil.copy(other.revocation_list, mine.revocation_list)
    with pytest.raises(InputError, match=r"revoked.crl: not signed by the swarm CA"):
        load_keyring(mine, NOW)
