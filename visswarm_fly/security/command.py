"""`visswarm-fly keys ...`: the swarm's CA, node keys, revocation and Zenoh configs.

keys init DIR --agents N | --ids 1,3,7 [--host H ...] [--days D]
keys add DIR --ids K [--host H ...] [--days D]        (re-issues a revoked node)
keys revoke DIR --ids K [--ground]
keys zenoh-config DIR --node agent-3 --listen tls/H:P --connect tls/H:P [-o FILE]
"""

from __future__ import annotations

import argparse
import datetime as dt
from pathlib import Path

from visswarm_fly.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="keys_command", metavar="ACTION", required=True)

    def hosts_and_days(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--host",
            action="append",
            metavar="HOST",
            help="an IP address or DNS name the nodes are reached at (repeatable;"
            " default 127.0.0.1 and localhost)",
        )
        p.add_argument("--days", type=int, default=365, help="certificate lifetime (default 365)")

    init = sub.add_parser("init", help="a new swarm CA and keys for the ground station and agents")
    init.add_argument("dir", metavar="DIR", type=Path)
    which = init.add_mutually_exclusive_group(required=True)
    which.add_argument("--agents", type=int, metavar="N", help="agents 1..N")
    which.add_argument("--ids", metavar="1,3,7", help="these agent ids")
    init.add_argument("--router", action="store_true", help="also a key for a Zenoh router")
    hosts_and_days(init)

    add = sub.add_parser("add", help="keys for more agents (or a revoked one re-issued)")
    add.add_argument("dir", metavar="DIR", type=Path)
    add.add_argument("--ids", metavar="K[,K...]")
    add.add_argument("--router", action="store_true", help="a key for a Zenoh router")
    hosts_and_days(add)

    revoke = sub.add_parser("revoke", help="revoke nodes (the CA-signed revoked.crl in DIR)")
    revoke.add_argument("dir", metavar="DIR", type=Path)
    revoke.add_argument("--ids", metavar="K[,K...]", help="agent ids to revoke")
    revoke.add_argument("--ground", action="store_true", help="revoke the ground station's key")
    revoke.add_argument("--router", action="store_true", help="revoke the router's key")

    config = sub.add_parser("zenoh-config", help="one node's Zenoh config (TLS, mTLS, ACL)")
    config.add_argument("dir", metavar="DIR", type=Path)
    config.add_argument("--node", required=True, help="ground or agent-<id>")
    config.add_argument("--listen", action="append", default=[], metavar="tls/HOST:PORT")
    config.add_argument("--connect", action="append", default=[], metavar="tls/HOST:PORT")
    config.add_argument("--swarm", default="visswarm", help="swarm name (default visswarm)")
    config.add_argument(
        "--mode",
        choices=("peer", "client", "router"),
        help="Zenoh mode (default: router for node router, else peer)",
    )
    config.add_argument(
        "--no-verify-names",
        action="store_true",
        help="accept a listener whose certificate does not name the host connected to"
        " (the CA and the access control by common name still apply)",
    )
    config.add_argument("-o", "--output", type=Path, help="file (default DIR/NODE.zenoh.json5)")


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def _check_days(days: int) -> int:
    if not 1 <= days <= 36500:
        raise InputError(f"--days: {days} is not 1..36500")
    return days


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.security import keydir as kd
    from visswarm_fly.security.keyring import load_keyring, revoke

    directory = kd.KeyDir(args.dir)
    action = args.keys_command
    if action in ("init", "add"):
        hosts = kd.check_hosts(args.host or kd.DEFAULT_HOSTS)
        days = _check_days(args.days)
    if action == "init":
        if args.agents is not None and not 1 <= args.agents <= kd.MAX_ID:
            raise InputError(f"--agents: {args.agents} is not 1..{kd.MAX_ID}")
        ids = tuple(range(1, args.agents + 1)) if args.agents else kd.parse_ids(args.ids)
        kd.init_keydir(args.dir, ids, hosts, _now(), days, router=args.router)
        print(f"{args.dir}: swarm CA, ground, {len(ids)} agents (keep ca.key off the drones)")
    elif action == "add":
        if not directory.ca_key.exists():
            raise InputError(f"{directory.ca_key}: missing (keys add needs the CA's key)")
        nodes = [kd.agent_name(k) for k in kd.parse_ids(args.ids)] if args.ids else []
        nodes += [kd.ROUTER] if args.router else []
        if not nodes:
            raise InputError("keys add: name --ids K and/or --router")
        revoked = load_keyring(directory, _now()).revoked
        kd.issue_nodes(directory, nodes, hosts, _now(), days, replace_revoked=revoked)
        print(f"{args.dir}: issued {', '.join(nodes)}")
    elif action == "revoke":
        nodes = [kd.agent_name(k) for k in kd.parse_ids(args.ids)] if args.ids else []
        nodes += [kd.GROUND] if args.ground else []
        nodes += [kd.ROUTER] if args.router else []
        if not nodes:
            raise InputError("keys revoke: name --ids K, --ground and/or --router")
        revocations = revoke(directory, nodes, _now())
        print(
            f"{directory.revocation_list}: number {revocations.number},"
            f" {len(revocations.serials)} revoked; hand it to every node"
        )
    else:
        from visswarm_fly.security.zenoh_config import config_text, node_config

        config = node_config(
            directory,
            args.node,
            args.listen,
            args.connect,
            swarm=_swarm(args.swarm),
            verify_names=not args.no_verify_names,
            mode=args.mode,
        )
        output = args.output or directory.path / f"{args.node}.zenoh.json5"
        output.write_text(config_text(config, args.node))
        print(output)
    return 0


def _swarm(name: str) -> str:
    from visswarm_fly.fadar.keys import check_swarm

    try:
        return check_swarm(name)
    except ValueError as error:
        raise InputError(f"--swarm: {error}") from None
