"""The optional fields of a command the ground station puts on the network.

`CommandFields` is the keyword arguments of a `fadar.messages.Command` beyond its header
(seq, stamp, sender, target, kind): the request fields a mission step gives
(`mission.interpreter.SendFields`: takeoff `altitude` m local z, target `position` ENU m or
`here`, direction `direction` unit ENU, swarm and speed `on`, speed `speed` m/s), plus the
mission hand-out's `mission_yaml` and `mission_hash` and a step command's execution time
`at` (unix s). A field left out is left unset on the command.
"""

from __future__ import annotations

from visswarm_fly.mission.interpreter import SendFields


class CommandFields(SendFields, total=False):
    mission_yaml: str
    mission_hash: str
    at: float


__all__ = ["CommandFields"]
