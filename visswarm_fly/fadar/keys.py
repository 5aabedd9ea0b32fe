"""The Zenoh key space (docs/flight.md), and the ids parsed back out of received keys.

    visswarm/<swarm>/pose/<id>     each agent, 10 Hz: its own position (`messages.Pose`)
    visswarm/<swarm>/cmd/<id>      ground station: a command for one agent (`messages.Command`)
    visswarm/<swarm>/cmd/all       ground station: a command for every agent
    visswarm/<swarm>/status/<id>   each agent, 2 Hz (`messages.Status`)
    visswarm/<swarm>/alive/<id>    each agent: a liveliness token
    visswarm/<swarm>/mission       ground station: the mission hand-out (a `Command` of kind
                                   "mission" carrying the YAML text and its hash), put with
                                   the latest value re-sent at 1 Hz while `mission run` runs
    visswarm/<swarm>/crl           ground station (secure mode): the swarm CA's revocation list
                                   (DER, as the CA signed it), put at 1 Hz (security/revocations.py)

`<swarm>` defaults to "visswarm"; an id is the vehicle's MAVLink system id (1..255).
"""

from __future__ import annotations

import re
from typing import Final

DEFAULT_SWARM = "visswarm"
ROOT = "visswarm"
ALL: Final = "all"

_SWARM_NAME = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")


def check_swarm(swarm: str) -> str:
    """The swarm name if it can be one key chunk (letters, digits, '_', '-'), else ValueError."""
    if not _SWARM_NAME.match(swarm):
        raise ValueError(f"swarm name {swarm!r}: use 1-64 letters, digits, '_' or '-'")
    return swarm


def _prefix(swarm: str) -> str:
    return f"{ROOT}/{check_swarm(swarm)}"


def pose_key(swarm: str, agent_id: int) -> str:
    return f"{_prefix(swarm)}/pose/{int(agent_id)}"


def pose_all(swarm: str) -> str:
    """Key expression matching every agent's pose."""
    return f"{_prefix(swarm)}/pose/*"


def cmd_key(swarm: str, target: int | str) -> str:
    """cmd/<id>, or cmd/all for target "all"."""
    if target == ALL:
        return f"{_prefix(swarm)}/cmd/{ALL}"
    return f"{_prefix(swarm)}/cmd/{int(target)}"


def status_key(swarm: str, agent_id: int) -> str:
    return f"{_prefix(swarm)}/status/{int(agent_id)}"


def status_all(swarm: str) -> str:
    return f"{_prefix(swarm)}/status/*"


def alive_key(swarm: str, agent_id: int) -> str:
    return f"{_prefix(swarm)}/alive/{int(agent_id)}"


def alive_all(swarm: str) -> str:
    return f"{_prefix(swarm)}/alive/*"


def mission_key(swarm: str) -> str:
    """The one key of the mission hand-out (our extension of the contract's key space)."""
    return f"{_prefix(swarm)}/mission"


def crl_key(swarm: str) -> str:
    """The key of the revocation-list hand-out (our extension of the contract's key space)."""
    return f"{_prefix(swarm)}/crl"


def id_from_key(key: str, kind: str, swarm: str | None = None) -> int:
    """The agent id at the end of `visswarm/<swarm>/<kind>/<id>`; ValueError if it is not one.

    `swarm`, when given, must match too. Ids are 1..255 (MAVLink system ids).
    """
    parts = str(key).split("/")
    if len(parts) != 4 or parts[0] != ROOT or parts[2] != kind:
        raise ValueError(f"key {key!r} is not {ROOT}/<swarm>/{kind}/<id>")
    if swarm is not None and parts[1] != swarm:
        raise ValueError(f"key {key!r} is not in swarm {swarm!r}")
    text = parts[3]
    if not text.isdigit() or not 1 <= int(text) <= 255:
        raise ValueError(f"key {key!r}: id {text!r} is not 1..255")
    return int(text)
