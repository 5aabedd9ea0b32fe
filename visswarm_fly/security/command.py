"""`visswarm-fly keys ...`: the swarm's CA, node keys, revocation and Zenoh configs.

keys init DIR --agents N | --ids 1,3,7 [--host H ...] [--node-host NODE=H[,H] ...] [--days D]
          [--ca-days D]
keys add DIR --ids K [--host H ...] [--node-host NODE=H[,H] ...] [--days D]
                                                    (re-issues a revoked or expired node)
keys revoke DIR --ids K [--ground]
keys export DIR --node agent-3 --out NODE_DIR       (what that node needs, nothing else)
keys zenoh-config DIR --node agent-3 --listen tls/H:P --connect tls/H:P [-o FILE]

DIR is the offline master copy (it holds ca.key and every key); a node runs on its own
directory from `keys export` (a node refuses the master copy). After `keys revoke`, copy
DIR/revoked.crl into the ground station's directory: it hands the list out in flight.

Node certificates are valid `--days` (default `keydir.DEFAULT_DAYS`, 30: a stolen key
that nobody revoked stops working by itself; it was 365). On `keys init` a given `--days`
is also the CA's, as it always was; without it the CA gets `keydir.CA_DEFAULT_DAYS` (365,
what it had), and `--ca-days` sets the CA's alone. Re-issue a node before its certificate
expires (`keys add` takes an expired node without `keys revoke`).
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
        p.add_argument(
            "--node-host",
            action="append",
            default=[],
            metavar="NODE=HOST[,HOST]",
            help="the host names of one node (e.g. agent-3=10.0.0.3): its certificate names"
            " these only, instead of the --host ones (repeatable)",
        )
        p.add_argument(
            "--days",
            type=int,
            help="certificate lifetime in days (default 30 for the nodes' certificates; on"
            " init, a given --days is the CA's too, else the CA gets 365)",
        )

    init = sub.add_parser("init", help="a new swarm CA and keys for the ground station and agents")
    init.add_argument("dir", metavar="DIR", type=Path)
    which = init.add_mutually_exclusive_group(required=True)
    which.add_argument("--agents", type=int, metavar="N", help="agents 1..N")
    which.add_argument("--ids", metavar="1,3,7", help="these agent ids")
    init.add_argument("--router", action="store_true", help="also a key for a Zenoh router")
    hosts_and_days(init)
    init.add_argument(
        "--ca-days", type=int, metavar="D", help="the CA's lifetime in days (default: --days"
        " if given, else 365)",
    )

    add = sub.add_parser("add", help="keys for more agents (or a revoked or expired one re-issued)")
    add.add_argument("dir", metavar="DIR", type=Path)
    add.add_argument("--ids", metavar="K[,K...]")
    add.add_argument("--router", action="store_true", help="a key for a Zenoh router")
    hosts_and_days(add)

    revoke = sub.add_parser("revoke", help="revoke nodes (the CA-signed revoked.crl in DIR)")
    revoke.add_argument("dir", metavar="DIR", type=Path)
    revoke.add_argument("--ids", metavar="K[,K...]", help="agent ids to revoke")
    revoke.add_argument("--ground", action="store_true", help="revoke the ground station's key")
    revoke.add_argument("--router", action="store_true", help="revoke the router's key")

    export = sub.add_parser(
        "export", help="one node's own key directory from the master copy DIR (no other keys)"
    )
    export.add_argument("dir", metavar="DIR", type=Path)
    export.add_argument("--node", required=True, help="ground, router or agent-<id>")
    export.add_argument("--out", required=True, type=Path, metavar="NODE_DIR",
                        help="the node's directory to make (mode 0700; new or empty)")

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


def _check_days(days: int, flag: str = "--days") -> int:
    if not 1 <= days <= 36500:
        raise InputError(f"{flag}: {days} is not 1..36500")
    return days


def lifetimes(days: int | None, ca_days: int | None) -> tuple[int, int]:
    """(node certificates, CA) lifetimes in days from `--days` and `--ca-days` (None: not
    given): nodes `days` or DEFAULT_DAYS; the CA `ca_days`, else a given `days` (what
    `--days` always meant on `keys init`), else CA_DEFAULT_DAYS. InputError out of range."""
    from visswarm_fly.security.keydir import CA_DEFAULT_DAYS, DEFAULT_DAYS

    nodes = DEFAULT_DAYS if days is None else _check_days(days)
    if ca_days is not None:
        return nodes, _check_days(ca_days, "--ca-days")
    return nodes, CA_DEFAULT_DAYS if days is None else nodes


def parse_node_hosts(values: list[str], nodes: list[str]) -> dict[str, tuple[str, ...]]:
    """`--node-host NODE=HOST[,HOST]` values as node -> hosts, for `nodes` (being issued);
    InputError naming the value otherwise."""
    from visswarm_fly.security.keydir import check_hosts

    found: dict[str, tuple[str, ...]] = {}
    for value in values:
        node, equals, hosts = value.partition("=")
        where = f"--node-host {value}"
        if not equals or not hosts:
            raise InputError(f"{where}: is not NODE=HOST[,HOST]")
        if node not in nodes:
            raise InputError(f"{where}: {node!r} is not issued here ({', '.join(nodes)})")
        if node in found:
            raise InputError(f"{where}: {node} named twice")
        found[node] = check_hosts([h.strip() for h in hosts.split(",")], where)
    return found


def run(args: argparse.Namespace) -> int:
    from visswarm_fly.security import keydir as kd
    from visswarm_fly.security.keyring import load_keyring, revoke

    directory = kd.KeyDir(args.dir)
    action = args.keys_command
    if action in ("init", "add"):
        hosts = kd.check_hosts(args.host or kd.DEFAULT_HOSTS)
        days, ca_days = lifetimes(args.days, getattr(args, "ca_days", None))
    if action == "init":
        if args.agents is not None and not 1 <= args.agents <= kd.MAX_ID:
            raise InputError(f"--agents: {args.agents} is not 1..{kd.MAX_ID}")
        ids = tuple(range(1, args.agents + 1)) if args.agents else kd.parse_ids(args.ids)
        issued = [kd.GROUND, *([kd.ROUTER] if args.router else []), *map(kd.agent_name, ids)]
        own = parse_node_hosts(args.node_host, issued)
        kd.init_keydir(args.dir, ids, hosts, _now(), days, router=args.router, node_hosts=own,
                       ca_days=ca_days)
        print(f"{args.dir}: swarm CA, ground, {len(ids)} agents: the offline master copy"
              " (keep it off the drones; each node runs on its own: `keys export`)")
    elif action == "add":
        if not directory.ca_key.exists():
            raise InputError(f"{directory.ca_key}: missing (keys add needs the CA's key)")
        nodes = [kd.agent_name(k) for k in kd.parse_ids(args.ids)] if args.ids else []
        nodes += [kd.ROUTER] if args.router else []
        if not nodes:
            raise InputError("keys add: name --ids K and/or --router")
        own = parse_node_hosts(args.node_host, nodes)
        now = _now()
        keyring = load_keyring(directory, now)
        out_of_force = frozenset(keyring.keys) - frozenset(keyring.in_force(now.timestamp()))
        kd.issue_nodes(directory, nodes, hosts, now, days, out_of_force, node_hosts=own)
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
            f" {len(revocations.serials)} revoked; copy it into the ground station's key"
            " directory (it hands the list out in flight)"
        )
    elif action == "export":
        from visswarm_fly.security.node import export_node

        export_node(args.dir, args.node, args.out, _now())
        print(f"{args.out}: {args.node}'s key directory (its own key only; copy it to the node)")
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
