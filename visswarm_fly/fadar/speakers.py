"""Two live speakers for one agent's identity: its key in use by two processes at once.

In secure mode every pose carries its `origin` (the signer and the boot id of its
envelope, fadar/codec.py): one process per key is the rule, and a restarted agent's old
boot falls silent before its new boot speaks. Each origin's poses span an interval of
sender stamps [first, last] (unix s). Two origins of the same id whose intervals overlap
were speaking at the same time: the key is in use twice (a stolen key, or a second process
started with the same key directory), whatever order the network delivered them in. A
restart never overlaps: its new boot's first pose is stamped after the old boot's last.

An id so found is `compromised` until `hold` s (our receive clock) after one of the two last
spoke, so that a short pause of the phantom does not clear it. Plain mode has no origins
(b"") and nothing to tell two processes apart: nothing is reported there.

Pure: every call passes the pose's stamp (unix s) and the receive time `now` (monotonic s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

MAX_ORIGINS = 4  # origins kept per id (a phantom restarting its process makes new boots)
HOLD_S = 5.0  # s an id stays compromised after the two speakers last overlapped


@dataclass
class Speaking:
    """One origin's poses for one id: first and last sender stamp, last receive time."""

    first: float  # unix s, sender stamp
    last: float  # unix s, sender stamp
    heard: float  # monotonic s, our receive time


@dataclass
class SpeakerWatch:
    """Which ids two origins speak for at once (`compromised`), from every pose heard."""

    hold: float = HOLD_S
    max_origins: int = MAX_ORIGINS
    _speaking: dict[int, dict[bytes, Speaking]] = field(default_factory=dict)
    _since: dict[int, float] = field(default_factory=dict)  # id -> monotonic s, found
    _seen: dict[int, float] = field(default_factory=dict)  # id -> monotonic s, last overlap

    def heard(self, agent_id: int, origin: bytes, stamp: float, now: float) -> bool:
        """Note a pose of `agent_id` from `origin`; True when this pose made the id
        compromised (it was not before)."""
        if not origin:
            return False
        origins = self._speaking.setdefault(agent_id, {})
        mine = origins.get(origin)
        if mine is None:
            if len(origins) >= self.max_origins:  # forget the origin heard longest ago
                del origins[min(origins, key=lambda o: origins[o].heard)]
            mine = origins[origin] = Speaking(stamp, stamp, now)
        else:
            mine.first, mine.last, mine.heard = min(mine.first, stamp), max(mine.last, stamp), now
        overlapping = any(
            o != origin and s.first <= mine.last and mine.first <= s.last
            and now - s.heard <= self.hold
            for o, s in origins.items()
        )
        if not overlapping:
            return False
        new = self.compromised_since(agent_id, now) is None
        self._seen[agent_id] = now
        if new:
            self._since[agent_id] = now
        return new

    def compromised_since(self, agent_id: int, now: float) -> float | None:
        """Monotonic s since when `agent_id` has had two speakers (None: it has not, or
        not within `hold` s)."""
        seen = self._seen.get(agent_id)
        if seen is None or now - seen > self.hold:
            return None
        return self._since.get(agent_id)

    def compromised(self, now: float) -> tuple[int, ...]:
        """The ids with two live speakers now, sorted."""
        return tuple(k for k in sorted(self._seen) if now - self._seen[k] <= self.hold)

    def forget(self, agent_id: int) -> None:
        """Nothing of `agent_id`'s speakers is kept (its liveliness gone, a new mission)."""
        self._speaking.pop(agent_id, None)


def key_in_use_text(ids: tuple[int, ...]) -> str:
    """What an operator reads about `ids`' keys in use twice, with the command that ends it."""
    names = ", ".join(f"agent-{k}" for k in ids)
    listed = ",".join(str(k) for k in ids)
    return (f"the key of {names} is in use by two processes at once (stolen?): revoke it on "
            f"the master copy, `visswarm-fly keys revoke DIR --ids {listed}`, and copy "
            f"revoked.crl to the ground station's key directory")
