"""`--keys DIR` / `--insecure` of the commands that join the swarm (`agent`, `mission ...`).

Secure by default: a node joins only with its keys (`--keys DIR`: the node's own key
directory, `visswarm-fly keys export`; it refuses the master copy with the CA's key, a
directory with another node's key, or trust files others may change). Then its Zenoh
settings go on TLS with mutual authentication and the swarm's access control (tcp/
endpoints become tls/), and every message is signed and checked
(`security.signed_codec.SignedCodec`). Without keys a node
runs only with an explicit `--insecure`, which prints `INSECURE_WARNING` on every start;
with neither, InputError (one line, exit 2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from visswarm_fly.errors import InputError
from visswarm_fly.fadar.codec import INSECURE_WARNING, PLAIN, Codec
from visswarm_fly.fadar.session import ZenohSettings
from visswarm_fly.security.signed_codec import SignedCodec

NO_KEYS = (
    "--keys DIR is required (the swarm's key directory, `visswarm-fly keys init`);"
    " --insecure runs without TLS, access control and signatures"
)


def add_security_arguments(parser: argparse._ActionsContainer) -> None:
    """`--keys DIR` and `--insecure` (exclusive) on `parser` (or an argument group)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--keys",
        type=Path,
        metavar="DIR",
        help="this node's key directory (`keys export`: ca.pem, the certificates, this"
        " node's .key only): TLS with mutual authentication, access control, signed messages",
    )
    group.add_argument(
        "--insecure",
        action="store_true",
        help="run WITHOUT keys: no TLS, no access control, no signatures (tests only)",
    )


def secure_or_insecure(
    args: argparse.Namespace, node: str, swarm: str, settings: ZenohSettings
) -> tuple[ZenohSettings, Codec]:
    """The Zenoh settings and codec of node `node` (`ground` or `agent-<id>`) as `--keys`
    or `--insecure` say: keys loaded once here (a fresh boot id), or the loud warning."""
    keys_dir = getattr(args, "keys", None)
    if keys_dir is None:
        if not getattr(args, "insecure", False):
            raise InputError(NO_KEYS)
        print(INSECURE_WARNING, file=sys.stderr, flush=True)
        return settings, PLAIN
    from visswarm_fly.security.node import check_node_directory, load_node

    if not Path(keys_dir).is_dir():
        raise InputError(f"{keys_dir}: --keys: not a directory")
    check_node_directory(keys_dir, node)  # its own directory, not the master copy
    secure = load_node(keys_dir, node, swarm)
    return secure.zenoh_settings(settings), SignedCodec(secure)
