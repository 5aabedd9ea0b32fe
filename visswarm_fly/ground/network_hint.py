"""One line that says which network the ground station listened on (when nobody answered).

Pure text from the swarm name and the Zenoh settings: `mission status` and `mission run`
print it when no agent was seen, so that a wrong `--swarm` or endpoint is obvious.
"""

from __future__ import annotations

from visswarm_fly.fadar.session import ZenohSettings


def network_used(swarm: str, settings: ZenohSettings) -> str:
    """'swarm 'NAME', listen ..., connect ...' (and the config file / scouting if set)."""
    parts = [f"swarm {swarm!r}"]
    parts.append("listen " + (", ".join(settings.listen) if settings.listen else "none"))
    parts.append("connect " + (", ".join(settings.connect) if settings.connect else "none"))
    if settings.config_file:
        parts.append(f"zenoh config {settings.config_file}")
    parts.append("multicast scouting " + ("on" if settings.multicast_scouting else "off"))
    return ", ".join(parts)


def nobody_seen(what: str, swarm: str, settings: ZenohSettings) -> str:
    """The line for "no agent was seen": what happened, the network used, what to check."""
    return (
        f"{what} on {network_used(swarm, settings)}; check that the agents run with "
        f"--swarm {swarm} and that their --zenoh-listen/--zenoh-connect endpoints reach these "
        "(address, port, firewall), with keys of the same swarm CA (--keys) or all --insecure"
    )
