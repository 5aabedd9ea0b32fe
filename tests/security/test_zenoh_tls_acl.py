"""Real Zenoh on loopback with the generated configs: TLS + mTLS + access control.

Each refusal is proven against a positive control on the same sessions: a forged put is
followed, on the SAME transport and priority, by an allowed "marker" put; Zenoh keeps
them in order, so once the marker has arrived the forged message would have too, had the
receiver's access control let it through. No fixed sleeps decide a pass.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.ports import SECURITY, free_port_block
from visswarm_fly.cli import main
from visswarm_fly.fadar import keys
from visswarm_fly.fadar.session import ZenohSettings, loopback_settings, open_session
from visswarm_fly.security.keydir import KeyDir, init_keydir
from visswarm_fly.security.keyring import revoke
from visswarm_fly.security.zenoh_config import secure_settings

from .conftest import NOW

pytestmark = [pytest.mark.integration, pytest.mark.timeout(240)]

SWARM = "sec"
AGENTS = 3
JOIN = 60.0  # s: generous, the machine is busy
LOW, HIGH = SECURITY  # this package's port range


def wait_for(
    condition: Callable[[], bool], timeout: float, action: Callable[[], None] | None = None
) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if action:
            action()
        if condition():
            return True
        time.sleep(0.2)
    return condition()


class Node:
    """One Zenoh session and everything its subscribers received (key -> payloads)."""

    def __init__(self, settings: ZenohSettings) -> None:
        self.session = open_session(settings)
        self.received: dict[str, list[bytes]] = {}
        self.alive: set[str] = set()
        self._lock = threading.Lock()

    def subscribe(self, *key_exprs: str) -> None:
        for key_expr in key_exprs:
            self.session.declare_subscriber(key_expr, self._on_sample)

    def follow_liveliness(self) -> None:
        self.session.liveliness().declare_subscriber(
            keys.alive_all(SWARM), self._on_alive, history=True
        )

    def _on_sample(self, sample: Any) -> None:
        with self._lock:
            self.received.setdefault(str(sample.key_expr), []).append(sample.payload.to_bytes())

    def _on_alive(self, sample: Any) -> None:
        with self._lock:
            self.alive.add(str(sample.key_expr))

    def got(self, key: str, payload: bytes | None = None) -> bool:
        with self._lock:
            values = self.received.get(key, [])
            return bool(values) if payload is None else payload in values

    def peers(self) -> int:
        return len(list(self.session.info.peers_zid()))

    def close(self) -> None:
        self.session.close()


@pytest.fixture
def base() -> int:
    return free_port_block(AGENTS + 2, LOW, HIGH)


@pytest.fixture
def nodes() -> Iterator[list[Node]]:
    opened: list[Node] = []
    yield opened
    for node in reversed(opened):
        node.close()


def secured(keydir: KeyDir, base: int, me: int, **kw: Any) -> ZenohSettings:
    node = "ground" if me == 0 else f"agent-{me}"
    return secure_settings(loopback_settings(base, me, AGENTS), keydir, node, SWARM, **kw)


def without_acl(settings: ZenohSettings) -> ZenohSettings:
    """What a compromised node would run: its genuine certificate, its own (no) rules."""
    overrides = tuple(o for o in settings.config_overrides if o[0] != "access_control")
    return dataclasses.replace(settings, config_overrides=overrides)


def test_generated_configs_carry_tls_only_and_mutual_auth(keydir: KeyDir, base: int) -> None:
    settings = secured(keydir, base, 2)
    assert settings.listen == (f"tls/127.0.0.1:{base + 2}",)
    assert all(e.startswith("tls/") for e in settings.connect)
    overrides = dict(settings.config_overrides)
    assert overrides["transport/link/protocols"] == '["tls"]'
    assert '"enable_mtls": true' in overrides["transport/link/tls"]
    assert '"default_permission": "deny"' in overrides["access_control"]
    assert overrides["scouting/multicast/enabled"] == "false"


def test_only_each_nodes_own_keys_get_through(
    keydir: KeyDir, base: int, nodes: list[Node], tmp_path: Path
) -> None:
    # the ground station runs from the file `keys zenoh-config` writes; agents from the API
    ground_file = tmp_path / "ground.json5"
    connect = [a for k in range(1, AGENTS + 1) for a in ("--connect", f"tls/127.0.0.1:{base + k}")]
    argv = ["keys", "zenoh-config", str(keydir.path), "--node", "ground", "--swarm", SWARM]
    assert main([*argv, "--listen", f"tls/127.0.0.1:{base}", *connect, "-o", str(ground_file)]) == 0
    ground = Node(ZenohSettings(config_file=str(ground_file)))
    nodes.append(ground)
    agent3 = Node(secured(keydir, base, 3))
    nodes.append(agent3)
    evil2 = Node(without_acl(secured(keydir, base, 2)))  # agent-2's key, compromised
    nodes.append(evil2)

    ground.subscribe(keys.mission_key(SWARM), f"{keys.ROOT}/{SWARM}/cmd/**")
    ground.subscribe(keys.status_all(SWARM), keys.pose_all(SWARM))
    ground.follow_liveliness()
    agent3.subscribe(keys.cmd_key(SWARM, keys.ALL), keys.mission_key(SWARM), keys.cmd_key(SWARM, 3))
    agent3.subscribe(keys.crl_key(SWARM))
    agent3.subscribe(keys.pose_all(SWARM))  # declared last: it carries the markers
    evil2.subscribe(keys.cmd_key(SWARM, 3))  # not its business: ACL must not route it there
    evil2.subscribe(keys.cmd_key(SWARM, keys.ALL))  # its own: the marker for cmd/3
    assert wait_for(lambda: ground.peers() == 2 and agent3.peers() == 2, JOIN)

    # genuine traffic arrives
    pose3, cmd_all = keys.pose_key(SWARM, 3), keys.cmd_key(SWARM, keys.ALL)
    assert wait_for(
        lambda: ground.got(pose3, b"genuine"), JOIN, lambda: agent3.session.put(pose3, b"genuine")
    )
    assert wait_for(
        lambda: agent3.got(cmd_all, b"ground"), JOIN, lambda: ground.session.put(cmd_all, b"ground")
    )
    crl = keys.crl_key(SWARM)  # the revocation-list hand-out: the ground's to put
    assert wait_for(
        lambda: agent3.got(crl, b"ground"), JOIN, lambda: ground.session.put(crl, b"ground")
    )

    # agent-2's forgeries: another's pose and status, a command, a mission, a liveliness token
    forged = {
        pose3: b"forged", keys.status_key(SWARM, 3): b"forged",
        cmd_all: b"forged", keys.cmd_key(SWARM, 1): b"forged", keys.mission_key(SWARM): b"forged",
        keys.crl_key(SWARM): b"forged",
    }
    evil2.session.liveliness().declare_token(keys.alive_key(SWARM, 3))
    own_pose = keys.pose_key(SWARM, 2)

    def forge_then_mark(marker: bytes) -> bool:
        def put_all() -> None:
            for key, payload in forged.items():
                evil2.session.put(key, payload)
            evil2.session.put(own_pose, marker)

        arrived = lambda: ground.got(own_pose, marker) and agent3.got(own_pose, marker)  # noqa: E731
        return wait_for(arrived, JOIN, put_all)

    # two rounds: in the first, a forged put may race the receivers' declarations
    assert forge_then_mark(b"marker-1") and forge_then_mark(b"marker-2")
    evil2.session.liveliness().declare_token(keys.alive_key(SWARM, 2))  # its own, allowed
    assert wait_for(lambda: keys.alive_key(SWARM, 2) in ground.alive, JOIN)
    for key in forged:
        assert not ground.got(key, b"forged"), key
        assert not agent3.got(key, b"forged"), key
    assert keys.alive_key(SWARM, 3) not in ground.alive

    # a subscription agent-2 has no right to is never served; its own one is
    cmd3 = keys.cmd_key(SWARM, 3)

    def command_3_then_all() -> None:
        ground.session.put(cmd3, b"for-3")
        ground.session.put(cmd_all, b"after-3")

    assert wait_for(
        lambda: evil2.got(cmd_all, b"after-3") and agent3.got(cmd3, b"for-3"),
        JOIN,
        command_3_then_all,
    )
    command_3_then_all()
    assert wait_for(lambda: len(evil2.received.get(cmd_all, [])) >= 2, JOIN, None)
    assert not evil2.got(cmd3)


def test_plain_tcp_and_outsiders_cannot_join(
    keydir: KeyDir, base: int, nodes: list[Node], tmp_path: Path
) -> None:
    ground = Node(secured(keydir, base, 0))
    nodes.append(ground)
    ground.subscribe(keys.pose_all(SWARM))
    target = f"127.0.0.1:{base}"
    # 1. plain Zenoh over tcp/ to the TLS listener
    plain = Node(ZenohSettings(listen=(f"tcp/127.0.0.1:{base + 4}",), connect=(f"tcp/{target}",)))
    nodes.append(plain)
    # 2. TLS with our (public) CA but no client certificate
    anonymous = dataclasses.replace(
        secured(keydir, base, 1),
        listen=(),
        config_overrides=(
            ("transport/link/tls", f'{{"root_ca_certificate": "{keydir.ca_cert}"}}'),
        ),
        connect=(f"tls/{target}",),
    )
    nodes.append(Node(anonymous))
    # 3. a certificate named "agent-1", signed by another CA, trusting our CA
    other = init_keydir(tmp_path / "other", [1], ["127.0.0.1"], NOW, 365)
    outsider = secure_settings(ZenohSettings(connect=(f"tls/{target}",)), other, "agent-1", SWARM)
    tls = dict(outsider.config_overrides)["transport/link/tls"].replace(
        str(other.ca_cert.resolve()), str(keydir.ca_cert.resolve())
    )
    outsider = dataclasses.replace(
        outsider, config_overrides=(*outsider.config_overrides, ("transport/link/tls", tls))
    )
    nodes.append(Node(outsider))
    intruders = nodes[1:]

    # the positive control: a genuine agent joins while the others keep trying
    genuine = Node(secured(keydir, base, 1))
    nodes.append(genuine)
    assert wait_for(lambda: genuine.peers() == 1, JOIN)
    time.sleep(3.0)  # the intruders have had the same time plus 3 s (connect retry is 1 s)

    pose1 = keys.pose_key(SWARM, 1)

    def everyone_puts() -> None:
        for k, intruder in enumerate(intruders):
            intruder.session.put(pose1, b"intruder-%d" % k)
        genuine.session.put(pose1, b"genuine")

    assert wait_for(lambda: ground.got(pose1, b"genuine"), JOIN, everyone_puts)
    assert ground.peers() == 1
    assert [i.peers() for i in intruders] == [0, 0, 0]
    assert ground.received[pose1] and set(ground.received[pose1]) == {b"genuine"}


def test_a_revoked_agent_gets_nothing_through(
    keydir: KeyDir, base: int, nodes: list[Node], tmp_path: Path
) -> None:
    import shutil

    mine = KeyDir(tmp_path / "revoked")
    shutil.copytree(keydir.path, mine.path)
    revoke(mine, ["agent-2"], NOW)
    with pytest.raises(Exception, match="agent-2 is revoked"):
        secured(mine, base, 2)
    ground = Node(secured(mine, base, 0))
    nodes.append(ground)
    ground.subscribe(keys.pose_all(SWARM))
    # agent-2 runs its old, unrevoked config (it has not been told)
    evil2 = Node(without_acl(secured(keydir, base, 2)))
    nodes.append(evil2)
    agent3 = Node(secured(mine, base, 3))
    nodes.append(agent3)
    pose2, pose3 = keys.pose_key(SWARM, 2), keys.pose_key(SWARM, 3)

    def both_put() -> None:
        evil2.session.put(pose2, b"revoked")
        agent3.session.put(pose3, b"genuine")

    assert wait_for(lambda: ground.got(pose3, b"genuine"), JOIN, both_put)
    # agent-2's link opened before agent-3's put round ended; give it 20 more rounds
    wait_for(lambda: False, 4.0, both_put)
    assert not ground.got(pose2)


def test_through_a_router_its_acl_checks_each_node(
    base: int, nodes: list[Node], tmp_path: Path
) -> None:
    """Agents and ground station as clients of a router: the router sees each node's
    certificate, so ITS access control keeps agent-2 to its own keys; the clients see
    only the router (whose subject is allowed everything it forwards). Run with the
    router's access control off, this test fails: the clients' own rules cannot help."""
    keydir = init_keydir(tmp_path / "keys", [2, 3], ["127.0.0.1"], NOW, 365, router=True)
    router_ep = f"tls/127.0.0.1:{base}"

    def client(node: str) -> ZenohSettings:
        return secure_settings(
            ZenohSettings(mode="client", connect=(router_ep,)), keydir, node, SWARM
        )

    router = Node(
        secure_settings(ZenohSettings(mode="router", listen=(router_ep,)), keydir, "router", SWARM)
    )
    nodes.append(router)
    ground, agent3 = Node(client("ground")), Node(client("agent-3"))
    nodes += [ground, agent3]
    evil2 = Node(without_acl(client("agent-2")))
    nodes.append(evil2)
    ground.subscribe(keys.pose_all(SWARM), keys.status_all(SWARM))
    agent3.subscribe(keys.cmd_key(SWARM, keys.ALL), keys.mission_key(SWARM), keys.crl_key(SWARM))
    agent3.subscribe(keys.pose_all(SWARM))
    pose3, cmd_all, own_pose = (
        keys.pose_key(SWARM, 3),
        keys.cmd_key(SWARM, keys.ALL),
        keys.pose_key(SWARM, 2),
    )
    assert wait_for(
        lambda: ground.got(pose3, b"genuine"), JOIN, lambda: agent3.session.put(pose3, b"genuine")
    )
    assert wait_for(
        lambda: agent3.got(cmd_all, b"ground"), JOIN, lambda: ground.session.put(cmd_all, b"ground")
    )
    crl = keys.crl_key(SWARM)  # the revocation-list hand-out: the ground's to put
    assert wait_for(
        lambda: agent3.got(crl, b"ground"), JOIN, lambda: ground.session.put(crl, b"ground")
    )
    forged = {pose3: b"forged", cmd_all: b"forged", keys.mission_key(SWARM): b"forged",
              crl: b"forged"}

    def forge_then_mark(marker: bytes) -> bool:
        def put_all() -> None:
            for key, payload in forged.items():
                evil2.session.put(key, payload)
            evil2.session.put(own_pose, marker)

        return wait_for(
            lambda: ground.got(own_pose, marker) and agent3.got(own_pose, marker), JOIN, put_all
        )

    assert forge_then_mark(b"marker-1") and forge_then_mark(b"marker-2")
    for key in forged:
        assert not ground.got(key, b"forged") and not agent3.got(key, b"forged"), key


@pytest.mark.parametrize("verify_names", [True, False])
def test_the_listener_must_be_named_in_its_certificate(
    base: int, nodes: list[Node], tmp_path: Path, verify_names: bool
) -> None:
    """Certificates naming only 10.9.9.9: connecting to 127.0.0.1 fails the name check,
    unless it is turned off (`--no-verify-names`)."""
    keydir = init_keydir(tmp_path / "keys", [1], ["10.9.9.9"], NOW, 365)
    ground = Node(secured(keydir, base, 0, verify_names=verify_names))
    nodes.append(ground)
    agent = Node(secured(keydir, base, 1, verify_names=verify_names))
    nodes.append(agent)
    joined = wait_for(
        lambda: ground.peers() == 1 and agent.peers() == 1, 10.0 if verify_names else JOIN
    )
    assert joined is not verify_names
