"""The operator's button presses: one action for one agent or for all, validated (pure).

A request body is JSON `{"action": "hold"|"land"|"abort"|"resume", "agent": K|"all"}`;
anything else is refused with a reason (HTTP 400) and counted, never sent to the swarm.
"""

from __future__ import annotations

from dataclasses import dataclass

ACTIONS = ("hold", "land", "abort", "resume")


@dataclass(frozen=True)
class DashboardCommand:
    action: str  # one of ACTIONS
    agents: tuple[int, ...]  # the mission's ids it is for
    everyone: bool  # "all": every agent of the mission


@dataclass(frozen=True)
class CommandResult:
    accepted: bool
    detail: str  # what was sent, or why not


def parse_command(body: object, ids: tuple[int, ...]) -> DashboardCommand | str:
    """The command of a request body (any value: its shape is checked here), or the
    reason it is refused."""
    if not isinstance(body, dict) or set(body) - {"action", "agent"}:
        return "body must be a JSON object with action and agent"
    action, agent = body.get("action"), body.get("agent")
    if action not in ACTIONS:
        return f"action must be one of {', '.join(ACTIONS)}"
    if agent == "all":
        return DashboardCommand(str(action), tuple(ids), True)
    if isinstance(agent, int) and not isinstance(agent, bool) and agent in ids:
        return DashboardCommand(str(action), (agent,), False)
    return f'agent must be "all" or one of the mission\'s ids {list(ids)}'


__all__ = ["ACTIONS", "CommandResult", "DashboardCommand", "parse_command"]
