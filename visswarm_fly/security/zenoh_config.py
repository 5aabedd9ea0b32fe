"""Each node's Zenoh configuration from the key directory: TLS only, mutual auth, ACL.

What every generated configuration says (the same for every node except its own files):

- `transport/link/protocols: ["tls"]`: the node neither listens nor connects on anything
  else, so a plain `tcp/` peer cannot even start a handshake.
- `transport/link/tls`: the swarm CA as the only root, the node's own certificate and key
  on both the listening and the connecting side, `enable_mtls` (a listener demands a
  client certificate signed by the CA), and `verify_name_on_connect` (the listener's
  certificate must name the host connected to: node certificates carry the hosts of
  `keys init --host`, by default 127.0.0.1 and localhost), and
  `close_link_on_expiration` (a link ends when the remote certificate expires).
- size limits (one node must not starve everyone): `low_pass_filter`
  on every ingress put, per kind of key, at 4 times the intake's caps
  (`fadar.intake.zenoh_size_limits`: pose 4 KiB, cmd 16 KiB, status 128 KiB, mission and
  everything else in the swarm the decoders' 256 kB plus the envelope), so that a message
  that large is dropped inside Zenoh and never reaches Python (the intake counts the near
  misses `too_large`); and `transport/link/rx/max_message_size` (`MAX_RX_MESSAGE_BYTES`,
  twice the largest message, the mission hand-out, instead of Zenoh's 1 GiB), the most a
  link reassembles from fragments (Zenoh drops a larger message, the link stays up).
- `scouting/multicast/enabled: false` and `scouting/gossip/enabled: false`: a node links
  only to the endpoints it is given (Zenoh's gossip would have peers tell each other
  of their neighbours' locators and connect there, around the topology the operator set).
- `access_control`: enabled, default deny, one subject per node in force: the common name
  of its CURRENT certificate, `<node>.<serial hex>` (keydir.transport_name). The policy
  is the swarm's, identical on every node, so that every RECEIVER enforces what each
  SENDER may do (ingress), whatever the sender's own configuration:

      agent-K  put               pose/K, status/K
               liveliness_token  alive/K
               declare_subscriber  pose/*, cmd/K, cmd/all, mission, crl
      ground   put               cmd/**, mission, crl (the revocation list it hands out)
               declare_subscriber  visswarm/<swarm>/**
      both     declare_liveliness_subscriber, liveliness_query  alive/*
      router   everything under visswarm/<swarm>/** (it forwards every node's traffic:
               the router's own copy of this policy checks each node it serves)
      any node (egress: what this node may send to a swarm node) everything under
               visswarm/<swarm>/**

  Zenoh matches the common name only, and its TLS reads no revocation list: a revoked
  (or expired, or replaced) certificate still opens a TLS link if the CA signed it. So
  only the certificates in force are listed (`Keyring.in_force`: neither revoked nor
  outside their validity period), each by its own name: a revoked node is left out, and
  a re-issued node (`keys revoke`, `keys add`) is listed by its new certificate only, so
  that its old one matches no subject and every message to or from it is denied,
  liveliness tokens included (that is what makes a token at alive/K the current agent K's,
  fadar.exchange.id_in_use). (That holds for configs made after the revocation; a running
  node learns of it from the ground station's hand-out, security/revocations.py, and then
  refuses its signatures.)

`node_config(...)` is the configuration as a JSON-able dict (written by `keys
zenoh-config`); `secure_settings(...)` turns plain `ZenohSettings` (e.g. the demo's
`loopback_settings`) into the same thing for `fadar.session.open_session`.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
from collections.abc import Sequence
from pathlib import Path

from visswarm_fly.errors import InputError
from visswarm_fly.fadar import keys as key_space
from visswarm_fly.fadar.intake import zenoh_size_limits
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.security.keydir import GROUND, ROUTER, KeyDir, agent_id_of, load_private_key
from visswarm_fly.security.keyring import check_in_force, load_keyring

MAX_RX_MESSAGE_BYTES = 512 * 1024  # bytes: twice the largest message (the mission hand-out)
ALL_MESSAGES = (
    "put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
    "liveliness_token", "liveliness_query", "declare_liveliness_subscriber",
)


def _rule(
    rule_id: str, messages: Sequence[str], flow: str, key_exprs: Sequence[str]
) -> dict[str, object]:
    return {
        "id": rule_id,
        "messages": list(messages),
        "flows": [flow],
        "permission": "allow",
        "key_exprs": list(key_exprs),
    }


def acl_policy(swarm: str, subjects: Sequence[tuple[str, str]]) -> dict[str, object]:
    """The swarm's `access_control` section for `subjects`: (node, the common name of its
    certificate in force), one per node (`Keyring.in_force`, `Keyring.transport_name`)."""
    prefix = f"{key_space.ROOT}/{key_space.check_swarm(swarm)}"
    rules = [
        _rule("egress", ALL_MESSAGES, "egress", [f"{prefix}/**"]),
        _rule("liveliness", ["declare_liveliness_subscriber", "liveliness_query"], "ingress",
              [key_space.alive_all(swarm)]),
    ]
    nodes = [node for node, _ in subjects]
    if len(set(nodes)) != len(nodes):
        raise ValueError("acl_policy: one certificate per node")
    listed = []
    policies = []
    for node, name in subjects:
        agent_id = agent_id_of(node)
        listed.append({"id": node, "cert_common_names": [name]})
        if node == ROUTER:
            own = [_rule(f"{node}-all", ALL_MESSAGES, "ingress", [f"{prefix}/**"])]
        elif agent_id is None:
            own = [
                _rule(f"{node}-put", ["put"], "ingress",
                      [f"{prefix}/cmd/**", key_space.mission_key(swarm), key_space.crl_key(swarm)]),
                _rule(f"{node}-sub", ["declare_subscriber"], "ingress", [f"{prefix}/**"]),
            ]
        else:
            own = [
                _rule(f"{node}-put", ["put"], "ingress",
                      [key_space.pose_key(swarm, agent_id), key_space.status_key(swarm, agent_id)]),
                _rule(f"{node}-token", ["liveliness_token"], "ingress",
                      [key_space.alive_key(swarm, agent_id)]),
                _rule(f"{node}-sub", ["declare_subscriber"], "ingress", [
                    key_space.pose_all(swarm),
                    key_space.cmd_key(swarm, agent_id),
                    key_space.cmd_key(swarm, key_space.ALL),
                    key_space.mission_key(swarm),
                    key_space.crl_key(swarm),
                ]),
            ]
        rules.extend(own)
        policies.append(
            {"id": node, "rules": [r["id"] for r in own] + ["liveliness"], "subjects": [node]}
        )
    if nodes:
        policies.append({"id": "egress", "rules": ["egress"], "subjects": list(nodes)})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": listed,
        "policies": policies,
    }


def tls_section(keydir: KeyDir, node: str, verify_names: bool = True) -> dict[str, object]:
    """`transport/link/tls` for `node` (absolute paths; the node's key is checked 0600)."""
    load_private_key(keydir.key(node))  # refuse a readable or broken key here, not in Zenoh
    cert, key = str(keydir.cert(node).resolve()), str(keydir.key(node).resolve())
    return {
        "root_ca_certificate": str(keydir.ca_cert.resolve()),
        "listen_certificate": cert,
        "listen_private_key": key,
        "connect_certificate": cert,
        "connect_private_key": key,
        "enable_mtls": True,
        "verify_name_on_connect": verify_names,
        "close_link_on_expiration": True,  # an expired certificate ends its link, too
    }


def check_endpoints(endpoints: Sequence[str], flag: str) -> tuple[str, ...]:
    """`endpoints` if each is `tls/HOST:PORT`; InputError otherwise (TLS only)."""
    for endpoint in endpoints:
        proto, _, address = endpoint.partition("/")
        host, _, port = address.rpartition(":")
        if proto != "tls" or not host or not port.split("#")[0].isdigit():
            raise InputError(f"{flag}: {endpoint!r} is not tls/HOST:PORT (TLS only)")
    return tuple(endpoints)


def _checked_node(keydir: KeyDir, node: str, now: dt.datetime) -> tuple[tuple[str, str], ...]:
    """(node, common name) of every certificate in force in the key directory at `now`,
    after checking that `node`'s own is one of them (InputError otherwise)."""
    try:
        agent_id_of(node)
    except ValueError as error:
        raise InputError(f"--node: {error}") from None
    keyring = load_keyring(keydir, now)
    check_in_force(keyring, keydir, node, now)
    return tuple((n, keyring.transport_name(n)) for n in keyring.in_force(now.timestamp()))


def secure_sections(
    keydir: KeyDir,
    node: str,
    swarm: str = key_space.DEFAULT_SWARM,
    verify_names: bool = True,
    now: dt.datetime | None = None,
) -> dict[str, object]:
    """The security sections of `node`'s config, keyed by Zenoh config path."""
    subjects = _checked_node(keydir, node, now or dt.datetime.now(dt.UTC))
    return {
        "transport/link/protocols": ["tls"],
        "transport/link/tls": tls_section(keydir, node, verify_names),
        "scouting/multicast/enabled": False,
        "scouting/gossip/enabled": False,
        "transport/link/rx/max_message_size": MAX_RX_MESSAGE_BYTES,
        "low_pass_filter": zenoh_size_limits(swarm),
        "access_control": acl_policy(swarm, subjects),
    }


def node_config(
    keydir: KeyDir,
    node: str,
    listen: Sequence[str],
    connect: Sequence[str],
    swarm: str = key_space.DEFAULT_SWARM,
    verify_names: bool = True,
    now: dt.datetime | None = None,
    mode: str | None = None,
) -> dict[str, object]:
    """`node`'s whole Zenoh config as a JSON-able dict. `mode`: peer (default), client
    (of a router), or router (the default for node `router`)."""
    mode = mode or ("router" if node == ROUTER else "peer")
    if mode not in ("peer", "client", "router"):
        raise InputError(f"--mode: {mode!r} is not peer, client or router")
    sections = secure_sections(keydir, node, swarm, verify_names, now)
    return {
        "mode": mode,
        "listen": {"endpoints": list(check_endpoints(listen, "--listen"))},
        "connect": {
            "endpoints": list(check_endpoints(connect, "--connect")),
            "retry": {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2},
        },
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {
            "link": {
                "protocols": sections["transport/link/protocols"],
                "tls": sections["transport/link/tls"],
                "rx": {"max_message_size": sections["transport/link/rx/max_message_size"]},
            }
        },
        "low_pass_filter": sections["low_pass_filter"],
        "access_control": sections["access_control"],
    }


def config_text(config: dict[str, object], node: str) -> str:
    """The JSON5 file `keys zenoh-config` writes (JSON with a header comment)."""
    header = (
        f"// Zenoh config of {node}, generated by `visswarm-fly keys zenoh-config`.\n"
        "// TLS only with mutual authentication; access control by certificate common name"
        " (NODE.SERIAL: the certificates in force when it was made).\n"
        "// Regenerate it (do not edit) after `keys add` or `keys revoke`, and before the"
        " certificates it lists expire.\n"
    )
    return header + json.dumps(config, indent=2) + "\n"


def _tls(endpoint: str) -> str:
    proto, _, rest = endpoint.partition("/")
    return f"tls/{rest}" if proto == "tcp" else endpoint


def secure_settings(
    settings: ZenohSettings,
    keydir: KeyDir | Path | str,
    node: str,
    swarm: str = key_space.DEFAULT_SWARM,
    verify_names: bool = True,
    now: dt.datetime | None = None,
) -> ZenohSettings:
    """`settings` secured for `node`: tcp/ endpoints become tls/, plus TLS, ACL, the size
    limits, no multicast or gossip scouting.

    E.g. `secure_settings(loopback_settings(B, 3, n), run_dir / "keys", "agent-3", swarm)`.
    InputError for a bad key directory, an unknown or revoked node or one whose certificate
    is not valid now, a readable key, or an
    endpoint that is neither tcp/ nor tls/.
    """
    keydir = keydir if isinstance(keydir, KeyDir) else KeyDir(Path(keydir))
    listen = check_endpoints([_tls(e) for e in settings.listen], "listen")
    connect = check_endpoints([_tls(e) for e in settings.connect], "connect")
    sections = secure_sections(keydir, node, swarm, verify_names, now)
    # always say where to listen: Zenoh's default (tcp/[::]:0 for a peer) is not TLS;
    # but a config file's own listen endpoints (they must be tls/) are kept
    if listen or not settings.config_file:
        sections["listen/endpoints"] = list(listen)
    overrides = tuple((key, json.dumps(value)) for key, value in sections.items())
    return dataclasses.replace(
        settings,
        listen=listen,
        connect=connect,
        multicast_scouting=False,
        config_overrides=settings.config_overrides + overrides,
    )


__all__ = ["GROUND", "acl_policy", "config_text", "node_config", "secure_settings"]
