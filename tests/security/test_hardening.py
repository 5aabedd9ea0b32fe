"""Hardening: gossip scouting off in the generated Zenoh configs (real sessions on
loopback), each node's certificate naming its own hosts only (`--node-host`), and the
dashboard refusing a non-loopback bind without TLS (or `--dashboard-insecure-bind`) and a
token under 128 bits."""

from __future__ import annotations

import asyncio
import datetime as dt
import json
import ssl
from pathlib import Path

import pytest
from cryptography import x509

from tests.cli.invoke import assert_refused, invoke
from tests.ports import DASHBOARD, SECURITY, free_port_block
from visswarm_fly.cli import main
from visswarm_fly.dashboard.server import DashboardServer, new_token
from visswarm_fly.errors import InputError
from visswarm_fly.fadar.session import ZenohSettings, build_config
from visswarm_fly.ground.operator_requests import CommandResult
from visswarm_fly.ground.snapshot import Snapshot
from visswarm_fly.security.keydir import KeyDir, init_keydir, load_certificate
from visswarm_fly.security.zenoh_config import node_config, secure_settings

from .conftest import NOW
from .test_zenoh_tls_acl import Node, wait_for

SWARM = "hard"
REPO = Path(__file__).resolve().parents[2]
MISSION = str(REPO / "mission" / "demo.yaml")


@pytest.fixture
def nodes() -> object:
    opened: list[Node] = []
    yield opened
    for node in reversed(opened):
        node.close()


def _secured(keydir: KeyDir, node: str, listen: int | None, connect: list[int]) -> ZenohSettings:
    settings = ZenohSettings(
        listen=(f"tcp/127.0.0.1:{listen}",) if listen else (),
        connect=tuple(f"tcp/127.0.0.1:{p}" for p in connect),
    )
    return secure_settings(settings, keydir, node, SWARM, now=NOW)


# ----------------------------------------------------------------- gossip


def test_generated_configs_switch_gossip_scouting_off(keydir: KeyDir) -> None:
    config = node_config(keydir, "agent-1", ["tls/127.0.0.1:7000"], [], now=NOW)
    assert config["scouting"]["gossip"]["enabled"] is False
    built = build_config(_secured(keydir, "agent-1", 7000, [7001]))
    assert json.loads(built.get_json("scouting/gossip/enabled")) is False


@pytest.mark.integration
@pytest.mark.timeout(120)
def test_a_peer_does_not_learn_the_others_by_gossip(keydir: KeyDir, nodes: list[Node]) -> None:
    """A line agent-1 <- ground <- agent-2: each links only to the peer it was told to.
    With gossip on, the ground tells agent-1 of agent-2 and the two connect directly."""
    base = free_port_block(3, *SECURITY)
    agent1 = Node(_secured(keydir, "agent-1", base + 1, []))
    nodes.append(agent1)
    ground = Node(_secured(keydir, "ground", base, [base + 1]))
    nodes.append(ground)
    agent2 = Node(_secured(keydir, "agent-2", base + 2, [base]))
    nodes.append(agent2)
    assert wait_for(lambda: ground.peers() == 2, 60.0), "the line did not form"
    linked = wait_for(lambda: agent1.peers() > 1 or agent2.peers() > 1, 10.0)
    assert not linked and agent1.peers() == 1 and agent2.peers() == 1


# ----------------------------------------------------------------- host names


def _names(path: Path) -> list[str]:
    san = load_certificate(path).extensions.get_extension_for_class(x509.SubjectAlternativeName)
    return [str(n) for n in san.value.get_values_for_type(x509.IPAddress)] + list(
        san.value.get_values_for_type(x509.DNSName)
    )


def test_each_node_certificate_names_its_own_hosts(tmp_path: Path) -> None:
    directory = tmp_path / "k"
    argv = [
        "keys",
        "init",
        str(directory),
        "--agents",
        "3",
        "--host",
        "10.0.0.100",
        "--node-host",
        "agent-1=10.0.0.1,drone1.local",
        "--node-host",
        "ground=10.0.0.200",
    ]
    assert main(argv) == 0
    kd = KeyDir(directory)
    assert _names(kd.cert("agent-1")) == ["10.0.0.1", "drone1.local"]
    assert _names(kd.cert("ground")) == ["10.0.0.200"]
    assert _names(kd.cert("agent-2")) == ["10.0.0.100"]  # --host: every other node, as before
    add = ["keys", "add", str(directory), "--ids", "4", "--node-host", "agent-4=10.0.0.4"]
    assert main(add) == 0
    assert _names(kd.cert("agent-4")) == ["10.0.0.4"]
    assert main(["keys", "add", str(directory), "--ids", "5"]) == 0
    assert _names(kd.cert("agent-5")) == ["127.0.0.1", "localhost"]  # the default hosts


@pytest.mark.parametrize(
    ("node_host", "problem"),
    [("agent-9=10.0.0.9", "is not issued here"), ("agent-1", "is not NODE=HOST"),
     ("agent-1=", "is not NODE=HOST"), ("agent-1=not a host", "is not an IP address"),
     ("router=10.0.0.5", "is not issued here"), ("pilot=10.0.0.5", "is not issued here")],
)
def test_bad_node_hosts_exit_2_with_one_line(tmp_path: Path, node_host: str, problem: str) -> None:
    argv = ["keys", "init", str(tmp_path / "k"), "--agents", "2", "--node-host", node_host]
    line = assert_refused(invoke(argv), argv)
    assert f"--node-host {node_host}: " in line and problem in line, line
    assert not (tmp_path / "k" / "ca.key").exists()


@pytest.mark.integration
@pytest.mark.timeout(120)
def test_a_listener_named_for_another_host_is_refused(tmp_path: Path, nodes: list[Node]) -> None:
    """agent-1's certificate names 10.9.9.9 only: the ground, connecting to it at
    127.0.0.1, refuses it; agent-2 (the default hosts) on the same ground is taken."""
    keydir = init_keydir(tmp_path / "keys", [1, 2], ["127.0.0.1"], NOW, 365,
                         node_hosts={"agent-1": ["10.9.9.9"]})
    base = free_port_block(3, *SECURITY)
    nodes.extend([Node(_secured(keydir, "agent-1", base + 1, [])),
                  Node(_secured(keydir, "agent-2", base + 2, []))])
    ground = Node(_secured(keydir, "ground", None, [base + 1, base + 2]))
    nodes.append(ground)
    assert wait_for(lambda: ground.peers() >= 1, 60.0), "agent-2 never linked"
    assert not wait_for(lambda: ground.peers() > 1, 10.0)
    assert nodes[0].peers() == 0 and nodes[1].peers() == 1


# ----------------------------------------------------------------- dashboard


def test_a_non_loopback_bind_needs_tls_or_the_explicit_flag() -> None:
    from visswarm_fly.dashboard.server import bind_problem

    for host in ("127.0.0.1", "127.0.0.9", "::1", "localhost"):
        assert bind_problem(host, tls=False, insecure_bind=False) is None, host
    for host in ("0.0.0.0", "::", "192.168.1.10", "ground.local"):
        problem = bind_problem(host, tls=False, insecure_bind=False)
        assert problem is not None and "--dashboard-insecure-bind" in problem, host
        assert bind_problem(host, tls=True, insecure_bind=False) is None
        assert bind_problem(host, tls=False, insecure_bind=True) is None


def _snapshot() -> Snapshot:
    return Snapshot("m", "mission", 0.0, False, 0.5, (), (), (), {})


def _server(token: str) -> DashboardServer:
    return DashboardServer("<html>", _snapshot, lambda c: CommandResult(True, ""), (1,), token)


def test_a_token_under_128_bits_is_refused() -> None:
    assert len(new_token()) >= 22
    _server(new_token())
    for token in ("", "secret", "a" * 21, "x" * 30 + "?&"):
        with pytest.raises(InputError, match="token"):
            _server(token)


def _run(argv: list[str]) -> list[str]:
    return ["mission", "run", MISSION, "--insecure", "--ready-timeout", "1", *argv]


@pytest.mark.timeout(120)
def test_mission_run_refuses_a_dashboard_beyond_loopback_without_tls(tmp_path: Path) -> None:
    port = free_port_block(1, *DASHBOARD)
    argv = _run(["--out", str(tmp_path / "run"), "--dashboard", f"0.0.0.0:{port}"])
    outcome = invoke(argv, timeout=60.0)
    assert outcome.code == 2 and "Traceback" not in outcome.err, outcome
    line = outcome.err_lines[-1]
    assert "--dashboard" in line and "0.0.0.0" in line and "TLS" in line, line


@pytest.mark.timeout(120)
def test_mission_run_refuses_a_short_dashboard_token(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("VISSWARM_DASHBOARD_TOKEN", "short")
    port = free_port_block(1, *DASHBOARD)
    argv = _run(["--out", str(tmp_path / "run"), "--dashboard", f"127.0.0.1:{port}"])
    outcome = invoke(argv, timeout=60.0)
    assert outcome.code == 2, outcome
    assert "VISSWARM_DASHBOARD_TOKEN" in outcome.err_lines[-1] and "128" in outcome.err


@pytest.mark.timeout(120)
def test_the_explicit_insecure_bind_runs_and_says_so_loudly(tmp_path: Path) -> None:
    port = free_port_block(1, *DASHBOARD)
    argv = _run(["--out", str(tmp_path / "run"), "--dashboard", f"0.0.0.0:{port}",
                 "--dashboard-insecure-bind"])
    outcome = invoke(argv, timeout=60.0)
    assert outcome.code == 1, outcome  # it ran: no agent was ready within 1 s
    assert "WARNING" in outcome.err and "without TLS" in outcome.err, outcome.err
    assert f"dashboard: http://0.0.0.0:{port}/?token=" in outcome.out


def _tls_files(tmp_path: Path) -> tuple[Path, Path, Path]:
    """A CA and a server certificate for 127.0.0.1 (the swarm's own issuing code)."""
    keys = init_keydir(tmp_path / "tls", [], ["127.0.0.1"], dt.datetime.now(dt.UTC), 2)
    return keys.ca_cert, keys.cert("ground"), keys.key("ground")


@pytest.mark.timeout(120)
def test_the_dashboard_serves_https_with_its_certificate(tmp_path: Path) -> None:
    import aiohttp

    ca, cert, key = _tls_files(tmp_path)
    port = free_port_block(1, *DASHBOARD)
    token = new_token()

    async def fetch() -> tuple[str, int]:
        from visswarm_fly.dashboard.server import tls_context

        server = _server(token)
        url = await server.start("0.0.0.0", port, tls_context(cert, key))
        client = ssl.create_default_context(cafile=str(ca))
        try:
            async with (
                aiohttp.ClientSession() as session,
                session.get(f"https://127.0.0.1:{port}/api/snapshot",
                            headers={"X-Dashboard-Token": token}, ssl=client) as answer,
            ):
                return url, answer.status
        finally:
            await server.close()

    url, status = asyncio.run(fetch())
    assert url.startswith(f"https://0.0.0.0:{port}/?token=") and status == 200


@pytest.mark.timeout(120)
def test_mission_run_takes_a_tls_dashboard_beyond_loopback(tmp_path: Path) -> None:
    _, cert, key = _tls_files(tmp_path)
    port = free_port_block(1, *DASHBOARD)
    argv = _run(["--out", str(tmp_path / "run"), "--dashboard", f"0.0.0.0:{port}",
                 "--dashboard-cert", str(cert), "--dashboard-key", str(key)])
    outcome = invoke(argv, timeout=60.0)
    assert outcome.code == 1, outcome  # it ran: no agent was ready within 1 s
    assert f"dashboard: https://0.0.0.0:{port}/?token=" in outcome.out
    broken = _run(
        [
            "--out",
            str(tmp_path / "run2"),
            "--dashboard",
            f"0.0.0.0:{port}",
            "--dashboard-cert",
            str(tmp_path / "nope.pem"),
            "--dashboard-key",
            str(key),
        ]
    )
    refused = invoke(broken, timeout=60.0)
    assert refused.code == 2 and "nope.pem" in refused.err_lines[-1], refused


def test_the_demo_serves_its_dashboard_on_loopback_only() -> None:
    argv = ["demo", "--dashboard", "0.0.0.0:8090"]
    line = assert_refused(invoke(argv, timeout=60.0), argv)
    assert "--dashboard" in line and "loopback only" in line, line
