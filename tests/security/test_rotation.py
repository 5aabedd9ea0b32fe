"""Key rotation: a revoked key gets nothing back when its node is re-issued, and every
certificate is valid for a period checked at load and on every signer lookup.

`keys revoke --ids 2` then `keys add --ids 2` (the rotation docs/flight.md gives) issues
agent 2 again. The stolen pre-revocation certificate is still the CA's and not expired,
so TLS (which reads no revocation list) lets it open links; what must hold is that the
access control of the fresh configs matches it to no subject (every certificate's common
name carries its own serial: `agent-2.<serial hex>`, and the configs list only the
certificates in force), so that it reads nothing, puts nothing and holds no liveliness
token, and the re-issued agent 2 is not refused as "id in use".
"""

from __future__ import annotations

import asyncio
import datetime as dt
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from cryptography.x509.oid import NameOID

from tests.fadar.test_neighbour_table import ORIGIN, pose_at
from tests.ports import SECURITY, free_port_block
from tests.security.test_zenoh_tls_acl import Node, without_acl
from visswarm_fly.cli import main
from visswarm_fly.errors import InputError
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.exchange import FadarExchange, id_in_use, sample_parts
from visswarm_fly.fadar.messages import Command, MessageError, encode_command
from visswarm_fly.fadar.neighbour_table import NeighbourTable
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.orders import Heartbeat
from visswarm_fly.security.keydir import (
    KeyDir,
    common_name,
    init_keydir,
    issue_nodes,
    load_certificate,
    load_private_key,
    write_certificate,
)
from visswarm_fly.security.keyring import load_keyring
from visswarm_fly.security.node import export_node, load_node
from visswarm_fly.security.signed_codec import SignedCodec
from visswarm_fly.security.zenoh_config import node_config, secure_settings

SWARM = "rot"
JOIN = 60.0  # s: generous, the machine is busy
SETTLE = 4.0  # s: what a denied message is given to arrive after the allowed ones did
LOW, HIGH = SECURITY


def keys_cli(*argv: str) -> int:
    return main(["keys", *argv])


def rotated(tmp_path: Path) -> tuple[KeyDir, Path]:
    """A master copy (CLI, real time) whose agent 2 was revoked and re-issued, and the
    stolen drone's directory of agent 2 from before (its old certificate and key)."""
    master = tmp_path / "master"
    assert keys_cli("init", str(master), "--agents", "3") == 0
    stolen = export_node(master, "agent-2", tmp_path / "stolen").path
    assert keys_cli("revoke", str(master), "--ids", "2") == 0
    assert keys_cli("add", str(master), "--ids", "2") == 0
    return KeyDir(master), stolen


def acl_common_names(config: dict[str, Any]) -> list[str]:
    return [n for s in config["access_control"]["subjects"] for n in s["cert_common_names"]]


def test_the_access_control_lists_only_the_certificates_in_force(tmp_path: Path) -> None:
    master, stolen = rotated(tmp_path)
    old = load_certificate(KeyDir(stolen).cert("agent-2"))
    new = load_certificate(master.cert("agent-2"))
    assert old.serial_number != new.serial_number
    assert common_name(old) != common_name(new)  # a transport identity per certificate
    names = acl_common_names(node_config(master, "ground", [], [], SWARM))
    assert common_name(old) not in names and common_name(new) in names
    current = [common_name(load_certificate(master.cert(n))) for n in master.nodes()]
    assert sorted(names) == sorted(current)  # one per node: its current certificate
    assert all(name.startswith(f"{n}.") for n, name in zip(master.nodes(), current, strict=True))


async def until(condition: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(0.1)
    return True


class Alive:
    """The liveliness tokens a session sees now (alive/* followed, with history)."""

    def __init__(self, session: Any) -> None:
        self.keys: set[str] = set()
        self._sub = session.liveliness().declare_subscriber(
            keys.alive_all(SWARM), self._on_alive, history=True
        )

    def _on_alive(self, sample: Any) -> None:
        key, _, gone = sample_parts(sample)
        (self.keys.discard if gone else self.keys.add)(key)


async def node(settings: ZenohSettings) -> Node:
    return await asyncio.to_thread(Node, settings)


def links_of(n: Node) -> set[str]:
    """The TLS identities (certificate common names) of the node's open links."""
    return {str(link.auth_identifier) for link in n.session.info.links()}


def heartbeat(codec: SignedCodec, k: int) -> bytes:
    cmd_all = keys.cmd_key(SWARM, keys.ALL)
    command = Command(seq=int(time.time() * 1000) + k, stamp=time.time(), sender="ground",
                      target=keys.ALL, order=Heartbeat())
    return codec.seal(encode_command(command), command.stamp, cmd_all)


@pytest.mark.integration
@pytest.mark.timeout(240)
@pytest.mark.asyncio
async def test_a_re_issued_nodes_old_key_reads_puts_and_holds_nothing(tmp_path: Path) -> None:
    master, stolen = rotated(tmp_path)
    names = ("ground", "agent-1", "agent-2")
    own = {n: export_node(master.path, n, tmp_path / n).path for n in names}  # all fresh
    base = free_port_block(4, LOW, HIGH)
    ports = dict(zip(names, (base, base + 1, base + 2), strict=True))
    everyone = tuple(f"tls/127.0.0.1:{p}" for p in ports.values())

    def settings(name: str) -> ZenohSettings:
        listen = (f"tls/127.0.0.1:{ports[name]}",)
        connect = tuple(f"tls/127.0.0.1:{p}" for n, p in ports.items() if n < name)
        return secure_settings(ZenohSettings(listen=listen, connect=connect), own[name],
                               name, SWARM)

    opened: list[Node] = []
    exchanges: list[FadarExchange] = []
    loop = asyncio.get_running_loop()
    cmd_all, pose2, status2 = (keys.cmd_key(SWARM, keys.ALL), keys.pose_key(SWARM, 2),
                               keys.status_key(SWARM, 2))
    try:
        # The thief: the stolen agent-2 directory, its own (no) rules, linked to everyone.
        thief = await node(without_acl(secure_settings(
            ZenohSettings(listen=(f"tls/127.0.0.1:{base + 3}",), connect=everyone),
            stolen, "agent-2", SWARM)))
        opened.append(thief)
        thief.subscribe(cmd_all, keys.cmd_key(SWARM, 2), keys.mission_key(SWARM),
                        keys.pose_all(SWARM))
        token = thief.session.liveliness().declare_token(keys.alive_key(SWARM, 2))  # kept
        old_key = SignedCodec(load_node(stolen, "agent-2", SWARM))

        ground, agent1, agent2 = [await node(settings(n)) for n in names]
        opened += [ground, agent1, agent2]
        ground.subscribe(keys.pose_all(SWARM), keys.status_all(SWARM))
        ground_sees = Alive(ground.session)
        agent1.subscribe(cmd_all)
        agent2.subscribe(cmd_all)
        # Its TLS links do open (the CA signed it, it has not expired) ...
        old_name = common_name(load_certificate(KeyDir(stolen).cert("agent-2")))
        assert await until(lambda: all(old_name in links_of(n) for n in (ground, agent1, agent2))
                           and agent1.peers() == 3 and agent2.peers() == 3, JOIN), [
            links_of(n) for n in (ground, agent1, agent2)]

        # ... but its token is nobody's: the re-issued agent 2 is not "in use" and starts.
        assert not await id_in_use(agent2.session, SWARM, 2, wait=SETTLE)
        assert keys.alive_key(SWARM, 2) not in ground_sees.keys
        table = NeighbourTable(ORIGIN, range(1, 4), own_id=1)
        watcher = FadarExchange(
            agent1.session,
            SWARM,
            1,
            table,
            loop,
            codec=SignedCodec(load_node(own["agent-1"], "agent-1", SWARM)),
        )
        watcher.start()
        exchanges.append(watcher)
        fresh = FadarExchange(
            agent2.session,
            SWARM,
            2,
            NeighbourTable(ORIGIN, range(1, 4), own_id=2),
            loop,
            codec=SignedCodec(load_node(own["agent-2"], "agent-2", SWARM)),
        )
        fresh.start()
        exchanges.append(fresh)
        assert await until(lambda: keys.alive_key(SWARM, 2) in ground_sees.keys, JOIN)
        assert await id_in_use(ground.session, SWARM, 2)  # the current key's token counts

        # Its poses are taken; the thief's (signed with the old key, or plain) never arrive.
        thief_puts: set[bytes] = set()
        seq = 0

        def both_fly() -> None:
            nonlocal seq
            seq += 1
            stamp = time.time()
            fresh.publish(pose_at(2, seq, (5.0, 0.0, 10.0), stamp=stamp))
            for key in (pose2, status2):
                for data in (old_key.seal(b"forged %d" % seq, stamp, key), b"plain %d" % seq):
                    thief_puts.add(data)
                    thief.session.put(key, data)

        async def fly(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                both_fly()
                await asyncio.sleep(0.1)

        end = time.monotonic() + JOIN
        while table.latest(2) is None and time.monotonic() < end:
            await fly(0.5)
        latest = table.latest(2)
        assert latest is not None and abs(latest.position[0] - 5.0) < 0.5, latest
        await fly(SETTLE)
        assert not table.dropped, table.dropped  # nothing of the thief's reached agent 1
        received = set(ground.received.get(pose2, [])) | set(ground.received.get(status2, []))
        assert received and not received & thief_puts

        # The ground's five commands to all: agents 1 and 2 read 5 of 5, the thief none.
        ground_codec = SignedCodec(load_node(own["ground"], "ground", SWARM))
        for k in range(5):
            ground.session.put(cmd_all, heartbeat(ground_codec, k))

        def five_each() -> bool:
            return (
                len(agent1.received.get(cmd_all, [])) == 5 == len(agent2.received.get(cmd_all, []))
            )

        assert await until(five_each, JOIN)
        await asyncio.sleep(SETTLE)
        heard = {k: [d for d in v if d not in thief_puts] for k, v in thief.received.items()}
        assert not any(heard.values()), heard  # (its own puts come back to it, locally)

        # It holds no token: alive/2 goes when agent 2 leaves, though the thief's is declared.
        fresh.close()
        exchanges.remove(fresh)
        assert await until(lambda: keys.alive_key(SWARM, 2) not in ground_sees.keys, JOIN)
        assert not await id_in_use(ground.session, SWARM, 2, wait=SETTLE)
        assert not await id_in_use(agent1.session, SWARM, 2, wait=1.0)
        assert old_name in links_of(ground)  # its link was open all along
        token.undeclare()
    finally:
        for ex in exchanges:
            ex.close()
        for n in reversed(opened):
            await asyncio.to_thread(n.close)


# ---------------------------------------------------------------------------- validity

NOW = dt.datetime(2026, 6, 1, 12, 0, tzinfo=dt.UTC)


def lifetime(cert: x509.Certificate) -> dt.timedelta:
    return cert.not_valid_after_utc - cert.not_valid_before_utc


def test_certificates_are_short_lived_by_default_and_days_keeps_its_meaning(
    tmp_path: Path,
) -> None:
    assert keys_cli("init", str(tmp_path / "a"), "--agents", "1") == 0
    a = KeyDir(tmp_path / "a")
    for n in a.nodes():  # 30 days (+ the 5 minutes of clock slack before the issue)
        assert lifetime(load_certificate(a.cert(n))) == dt.timedelta(days=30, minutes=5), n
    assert lifetime(load_certificate(a.ca_cert)) == dt.timedelta(days=365, minutes=5)
    assert keys_cli("init", str(tmp_path / "b"), "--agents", "1", "--days", "7") == 0
    b = KeyDir(tmp_path / "b")  # --days given: the CA and the nodes, as documented
    for path in (b.ca_cert, *(b.cert(n) for n in b.nodes())):
        assert lifetime(load_certificate(path)) == dt.timedelta(days=7, minutes=5), path
    assert keys_cli("init", str(tmp_path / "c"), "--agents", "1", "--ca-days", "900") == 0
    c = KeyDir(tmp_path / "c")
    assert lifetime(load_certificate(c.ca_cert)) == dt.timedelta(days=900, minutes=5)
    assert lifetime(load_certificate(c.cert("agent-1"))) == dt.timedelta(days=30, minutes=5)
    assert keys_cli("add", str(tmp_path / "a"), "--ids", "2", "--days", "3") == 0
    assert lifetime(load_certificate(a.cert("agent-2"))) == dt.timedelta(days=3, minutes=5)


def test_a_certificate_that_expires_while_a_node_runs_is_refused_from_then_on(
    tmp_path: Path,
) -> None:
    keydir = init_keydir(tmp_path / "k", [1], ["127.0.0.1"], NOW, 365)
    issue_nodes(keydir, ["agent-2"], ["127.0.0.1"], NOW, 1)  # `keys add --ids 2 --days 1`
    agent1 = load_node(keydir.path, "agent-1", SWARM, NOW)
    agent2 = load_node(keydir.path, "agent-2", SWARM, NOW)
    pose = keys.pose_key(SWARM, 2)
    t = NOW.timestamp()
    assert agent1.guard.open(pose, agent2.sealer.seal(b"p", t + 60, pose), t + 60) == b"p"
    late = t + dt.timedelta(days=1, minutes=1).total_seconds()  # agent 1 still running
    with pytest.raises(MessageError) as caught:
        agent1.guard.open(pose, agent2.sealer.seal(b"p", late, pose), late)
    assert caught.value.reason == "expired"
    # started a day later: agent 1 runs without agent 2 (not in its access control),
    # agent 2 itself refuses to start or be exported, naming its certificate
    later = NOW + dt.timedelta(days=2)
    keyring = load_keyring(keydir, later)
    with pytest.raises(MessageError) as caught:
        keyring.signer_key("agent-2", later.timestamp())
    assert caught.value.reason == "expired"
    names = acl_common_names(node_config(keydir, "agent-1", [], [], SWARM, now=later))
    assert len(names) == 2 and not any(n.startswith("agent-2.") for n in names), names
    with pytest.raises(InputError, match=r"agent-2.pem: valid .* not now"):
        load_node(keydir.path, "agent-2", SWARM, later)
    with pytest.raises(InputError, match=r"agent-2.pem: valid .* not now"):
        export_node(keydir.path, "agent-2", tmp_path / "out", later)
    with pytest.raises(InputError, match=r"agent-2.pem: valid .* not now"):
        node_config(keydir, "agent-2", [], [], SWARM, now=later)


def test_an_expired_node_is_re_issued_by_keys_add(tmp_path: Path) -> None:
    master = tmp_path / "m"
    issued = dt.datetime.now(dt.UTC) - dt.timedelta(days=40)
    kd = init_keydir(master, [1], ["127.0.0.1"], issued, 365)
    issue_nodes(kd, ["agent-2"], ["127.0.0.1"], issued, 30)  # expired 10 days ago
    old = load_certificate(kd.cert("agent-2")).serial_number
    assert keys_cli("add", str(master), "--ids", "2") == 0  # no revocation needed
    assert load_certificate(kd.cert("agent-2")).serial_number != old
    load_node(master, "agent-2", SWARM)
    assert keys_cli("add", str(master), "--ids", "1") == 2  # one in force is never replaced


def test_a_common_name_without_its_serial_is_refused(tmp_path: Path) -> None:
    keydir = init_keydir(tmp_path / "k", [1, 2], ["127.0.0.1"], NOW, 365)
    ca_key = load_private_key(keydir.ca_key)
    ca = load_certificate(keydir.ca_cert)
    key = Ed25519PrivateKey.generate()
    legacy = (  # what the CA issued before: common name `agent-2`, shared by every re-issue
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "agent-2")]))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(NOW - dt.timedelta(minutes=5))
        .not_valid_after(NOW + dt.timedelta(days=30))
        .sign(ca_key, None)
    )
    write_certificate(keydir.cert("agent-2"), legacy)
    with pytest.raises(InputError, match=r"agent-2.pem: common name 'agent-2' .*serial"):
        load_keyring(keydir, NOW)
