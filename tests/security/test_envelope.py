"""The signed envelope: round trip, and each way to forge, move, tamper or replay one."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security import envelope
from visswarm_fly.security.envelope import Sealer, new_boot_id, seal
from visswarm_fly.security.keydir import KeyDir, init_keydir, load_private_key
from visswarm_fly.security.keyring import Keyring, load_keyring, revoke
from visswarm_fly.security.replay import ReplayWindow

from .conftest import NOW

T = NOW.timestamp()
TOPIC = "visswarm/visswarm/cmd/all"
PAYLOAD = b'{"v":1,"seq":0,"kind":"land"}'


@pytest.fixture(scope="module")
def keyring(keydir: KeyDir) -> Keyring:
    return load_keyring(keydir, NOW)


def failure(data: bytes, keyring: Keyring, signer: str = "ground", **kw: object) -> str:
    window = kw.pop("window", ReplayWindow())
    with pytest.raises(MessageError) as caught:
        envelope.open(data, keyring, signer, kw.pop("now", T), window, **kw)  # type: ignore[arg-type]
    return caught.value.reason


def test_round_trip(keydir: KeyDir, keyring: Keyring) -> None:
    sealer = Sealer("ground", load_private_key(keydir.key("ground")))
    window = ReplayWindow()
    for k in range(3):
        data = sealer.seal(PAYLOAD + bytes([k]), T, TOPIC)
        opened = envelope.open(data, keyring, "ground", T + 0.5, window, TOPIC)
        assert opened == PAYLOAD + bytes([k])
    assert sealer.seq == 3
    assert Sealer("ground", sealer.private_key).boot_id != sealer.boot_id  # fresh per start


def test_every_flipped_bit_is_refused(keydir: KeyDir, keyring: Keyring) -> None:
    data = seal(PAYLOAD, "ground", load_private_key(keydir.key("ground")), new_boot_id(), 5, T)
    for index in range(len(data)):
        for bit in (0x01, 0x80):
            tampered = bytearray(data)
            tampered[index] ^= bit
            assert failure(bytes(tampered), keyring) in (
                "bad_signature", "undecodable", "wrong_signer"
            ), index
    # a payload byte (the mission's text, say) is a bad signature, not anything milder
    tampered = bytearray(data)
    tampered[len(data) - 64 - 3] ^= 0x01
    assert failure(bytes(tampered), keyring) == "bad_signature"


def test_signed_with_another_nodes_key(keydir: KeyDir, keyring: Keyring) -> None:
    """agent-2 (compromised) claims to be the ground station: its key does not verify."""
    forged = seal(PAYLOAD, "ground", load_private_key(keydir.key("agent-2")), new_boot_id(), 0, T)
    assert failure(forged, keyring) == "bad_signature"
    honest = seal(PAYLOAD, "agent-2", load_private_key(keydir.key("agent-2")), new_boot_id(), 0, T)
    assert failure(honest, keyring, "ground") == "wrong_signer"  # a command must be the ground's
    assert failure(honest, keyring, "agent-3") == "wrong_signer"  # pose/3 must be agent-3's


def test_unknown_and_foreign_signers(keydir: KeyDir, keyring: Keyring, tmp_path: Path) -> None:
    other = init_keydir(tmp_path / "other", [9], ["127.0.0.1"], NOW, 365)
    stranger = seal(PAYLOAD, "agent-9", load_private_key(other.key("agent-9")), new_boot_id(), 0, T)
    assert failure(stranger, keyring, "agent-9") == "unknown_signer"
    impostor = seal(PAYLOAD, "ground", load_private_key(other.key("ground")), new_boot_id(), 0, T)
    assert failure(impostor, keyring) == "bad_signature"


def test_a_revoked_signer(keydir: KeyDir, tmp_path: Path) -> None:
    mine = KeyDir(tmp_path / "copy")
    shutil.copytree(keydir.path, mine.path)
    revoke(mine, ["agent-2"], NOW)
    keyring = load_keyring(mine, NOW)
    data = seal(PAYLOAD, "agent-2", load_private_key(mine.key("agent-2")), new_boot_id(), 0, T)
    assert failure(data, keyring, "agent-2") == "revoked"


def test_moved_to_another_key(keydir: KeyDir, keyring: Keyring) -> None:
    data = seal(PAYLOAD, "ground", load_private_key(keydir.key("ground")), new_boot_id(), 0, T,
                topic="visswarm/visswarm/cmd/1")
    assert failure(data, keyring, topic="visswarm/visswarm/cmd/2") == "bad_signature"


def test_a_captured_message_replayed(keydir: KeyDir, keyring: Keyring) -> None:
    data = seal(PAYLOAD, "ground", load_private_key(keydir.key("ground")), new_boot_id(), 0, T)
    window = ReplayWindow(max_age=10.0)
    envelope.open(data, keyring, "ground", T, window)
    assert failure(data, keyring, window=window, now=T + 1) == "replayed"
    assert failure(data, keyring, window=ReplayWindow(), now=T + 60) == "stale"  # later: too old


def test_not_an_envelope(keyring: Keyring) -> None:
    for data in (b"", b'{"v":1}', b"VSE1" + bytes(200), b"VSE1\x00" + bytes(200)):
        assert failure(data, keyring) == "undecodable"
