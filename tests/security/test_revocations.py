"""The revocation list in flight, without the network: the CRL-number rule, the CA's
signature, the agent's feed (what it counts) and the ground's hand-out (what it reads)."""

from __future__ import annotations

import asyncio
import datetime as dt
import os
import shutil
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import serialization

from visswarm_fly import orders
from visswarm_fly.decisions.lifecycle import Land, Lifecycle, Request, State
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security.keydir import KeyDir, init_keydir, load_private_key
from visswarm_fly.security.keyring import MAX_CRL_BYTES, load_keyring, revoke
from visswarm_fly.security.node import SecureNode, load_node
from visswarm_fly.security.revocations import RevocationFeed, RevocationHandout

from .conftest import NOW

S = "sw"
T = NOW.timestamp()


def mine(keydir: KeyDir, tmp_path: Path) -> KeyDir:
    target = KeyDir(tmp_path / "keys")
    shutil.copytree(keydir.path, target.path)
    return target


def reason_of(node: SecureNode, data: bytes) -> str:
    with pytest.raises(MessageError) as caught:
        node.guard.apply_revocation_list(data)
    return caught.value.reason


def forged_list(
    keydir: KeyDir, signer: str, number: int, nodes: list[str], now: dt.datetime = NOW
) -> bytes:
    """A CRL naming the CA as its issuer, revoking `nodes`, signed by `signer`'s key."""
    keyring = load_keyring(keydir, now)
    builder = (
        x509.CertificateRevocationListBuilder()
        .issuer_name(keyring.ca.subject)
        .last_update(now)
        .next_update(now + dt.timedelta(days=1))
        .add_extension(x509.CRLNumber(number), critical=False)
    )
    for node in nodes:
        builder = builder.add_revoked_certificate(
            x509.RevokedCertificateBuilder()
            .serial_number(keyring.serials[node])
            .revocation_date(now)
            .build()
        )
    crl = builder.sign(load_private_key(keydir.key(signer)), None)
    return crl.public_bytes(serialization.Encoding.DER)


def test_the_crl_number_rule_newer_only_never_a_roll_back(
    keydir: KeyDir, tmp_path: Path
) -> None:
    k = mine(keydir, tmp_path)
    agent1 = load_node(k.path, "agent-1", S, NOW)  # loaded before any revocation
    assert agent1.guard.revocation_number == -1
    revoke(k, ["agent-2"], NOW)
    list0 = k.revocation_list.read_bytes()
    assert agent1.guard.apply_revocation_list(list0) == {"agent-2"}
    assert agent1.guard.apply_revocation_list(list0) == frozenset()  # the same list again
    revoke(k, ["agent-3"], NOW)
    list1 = k.revocation_list.read_bytes()
    assert agent1.guard.apply_revocation_list(list1) == {"agent-3"}
    assert agent1.guard.revocation_number == 1
    assert reason_of(agent1, list0) == "rolled_back"  # list 0 after list 1
    assert agent1.guard.keyring.revoked == {"agent-2", "agent-3"}
    # DER (what the ground puts) and PEM (the file) are the same list
    der = x509.load_pem_x509_crl(list1).public_bytes(serialization.Encoding.DER)
    fresh = load_node(keydir.path, "agent-1", S, NOW)
    assert fresh.guard.apply_revocation_list(der) == {"agent-2", "agent-3"}
    # from then on the revoked node's messages are refused as `revoked`
    pose2 = keys.pose_key(S, 2)
    agent2 = load_node(keydir.path, "agent-2", S, NOW)
    with pytest.raises(MessageError) as caught:
        fresh.guard.open(pose2, agent2.sealer.seal(b"p", T, pose2), T)
    assert caught.value.reason == "revoked"


def test_only_the_ca_can_revoke(keydir: KeyDir, tmp_path: Path) -> None:
    agent1 = load_node(keydir.path, "agent-1", S, NOW)
    # a (stolen, or revoked) ground key signs a list revoking agents 2 and 3: refused
    by_ground = forged_list(keydir, "ground", 7, ["agent-2", "agent-3"])
    assert reason_of(agent1, by_ground) == "bad_signature"
    by_agent = forged_list(keydir, "agent-2", 8, ["agent-3"])
    assert reason_of(agent1, by_agent) == "bad_signature"
    other = init_keydir(tmp_path / "other", [1], ["127.0.0.1"], NOW, 365)
    revoke(other, ["agent-1"], NOW)  # another swarm's CA
    assert reason_of(agent1, other.revocation_list.read_bytes()) == "bad_signature"
    assert reason_of(agent1, b"\x30\x03junk") == "undecodable"
    assert reason_of(agent1, b"\x30" * (MAX_CRL_BYTES + 1)) == "undecodable"
    assert agent1.guard.keyring.revoked == frozenset()
    assert agent1.guard.revocation_number == -1
    # the genuine CA's list is still taken afterwards
    k = mine(keydir, tmp_path)
    revoke(k, ["agent-3"], NOW)
    assert agent1.guard.apply_revocation_list(k.revocation_list.read_bytes()) == {"agent-3"}


def test_the_agents_feed_counts_what_it_refuses_and_notes_its_own_revocation(
    keydir: KeyDir, tmp_path: Path
) -> None:
    k = mine(keydir, tmp_path)
    loop = asyncio.new_event_loop()
    try:
        node = load_node(k.path, "agent-2", S, NOW)
        feed = RevocationFeed(None, S, loop, node)
        heard: list[tuple[int, frozenset[str]]] = []
        feed.listeners.append(lambda number, names: heard.append((number, names)))
        assert feed.offer(forged_list(k, "ground", 5, ["agent-1"])) == frozenset()
        assert feed.offer(b"junk") == frozenset()
        assert feed.dropped == {"bad_signature": 1, "undecodable": 1}
        revoke(k, ["agent-3"], NOW)
        list0 = k.revocation_list.read_bytes()
        assert feed.offer(list0) == {"agent-3"} and not feed.own_revoked
        assert feed.offer(list0) == frozenset()  # 1 Hz repeats: nothing new, not counted
        revoke(k, ["agent-2"], NOW)
        list1 = k.revocation_list.read_bytes()
        assert feed.offer(list1) == {"agent-2"}
        assert "agent-2" in feed.own_revoked and "revocation list 1" in feed.own_revoked
        assert feed.offer(list0) == frozenset() and feed.dropped["rolled_back"] == 1
        assert heard == [(0, {"agent-3"}), (1, {"agent-2"})]
    finally:
        loop.close()


def test_the_ground_hands_out_the_files_list_and_follows_its_changes(
    keydir: KeyDir, tmp_path: Path
) -> None:
    k = mine(keydir, tmp_path)
    said: list[str] = []
    ground = load_node(k.path, "ground", S, NOW)
    hand_out = RevocationHandout(None, S, ground, said.append)
    hand_out.poll()
    assert hand_out.current is None and not said  # nothing revoked: nothing to hand out
    revoke(k, ["agent-2"], NOW)
    hand_out.poll()
    assert hand_out.number == 0 and hand_out.current is not None
    assert x509.load_der_x509_crl(hand_out.current).get_revoked_certificate_by_serial_number(
        ground.guard.keyring.serials["agent-2"]
    )
    assert ground.guard.keyring.revoked == {"agent-2"}  # the station's own record drops it
    assert "revocation list 0" in said[-1] and "agent-2" in said[-1]
    hand_out.poll()
    assert len(said) == 1  # an unchanged file is not read again
    held, good = hand_out.current, k.revocation_list.read_bytes()
    k.revocation_list.write_bytes(b"-----BEGIN X509 CRL-----\nAAAA\n-----END X509 CRL-----\n")
    os.utime(k.revocation_list, ns=(1, 1))
    hand_out.poll()
    assert hand_out.current == held and "not handed out" in said[-1]  # the good list stays
    k.revocation_list.write_bytes(good)
    revoke(k, ["ground"], NOW)  # list 1: the station's own key
    hand_out.poll()
    assert hand_out.number == 1 and "own key (ground) is revoked" in said[-1]


def test_a_revoked_agent_lands_and_flies_no_more() -> None:
    why = "this agent's key (agent-2) is revoked (revocation list 0)"
    for state in (State.TAKING_OFF, State.HOLD, State.GOTO, State.SWARM, State.FAILSAFE):
        life = Lifecycle(state)
        d = life.on_revoked(why)
        assert d.accepted and d.effects == (Land(),) and life.state is State.LANDING
        assert life.reason == why and not life.may_exit(armed=True)
    life = Lifecycle(State.LANDING)
    assert not life.on_revoked(why).accepted and life.state is State.LANDING
    life = Lifecycle(State.IDLE)
    assert not life.on_revoked(why).accepted and life.may_exit(armed=False)
    for req in (Request(orders.Takeoff(10.0)), Request(orders.Resume())):
        d = life.request(req)
        assert not d.accepted and why in d.reason
