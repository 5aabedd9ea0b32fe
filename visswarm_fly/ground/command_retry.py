"""Synchronised step commands on the ground: their execution time, retries, the silent agents.

Each mission step's commands go out stamped `at` = the station's clock (unix s; the host's,
NTP/PTP-synchronised like the agents' `--clock host`, or as close to GNSS time as the
agents' autopilots) + `lead` (s, default 0.5: well above the command latency of a working
link, so every agent carries the command out in the same instant; `agent.command_schedule`),
made longer when an agent reports its commands arriving later (`command_lead`).

`CommandRetry` follows each such command until every agent it was for has acknowledged it:
an agent's status carries the ack of the last command it handled, and agents handle one
sender's commands in sequence order, so an ack with a sequence number at or above the
command's answers it (accepted or refused). An agent answers a timed command when it
carries it out; one that has not answered `retry_after` s after that time (or after a
retry) gets the command again on its own key (a new sequence number, the same `at`:
by then usually past, so it is carried out at once and counted late); after `tries` sends
without an answer it is given up and listed in `never_acknowledged`.

Pure: times (monotonic s) passed in.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import TypedDict

from visswarm_fly.orders import Order

DEFAULT_LEAD = 0.5  # s from the step to its execution time
RETRY_AFTER = 1.5  # s without an answer before the command goes again (lead + 2 Hz status)
TRIES = 3  # sends (the first and two retries) before an agent is given up


MAX_LEAD = 5.0  # s: a link slower than this is the failsafes' business, not the lead's


def command_lead(delays: Iterable[float], default: float = DEFAULT_LEAD) -> float:
    """The lead (s) for the agents' reported command delays (status `command_delay`): twice
    the worst plus 0.1 s, at least `default`, at most MAX_LEAD."""
    worst = max(delays, default=0.0)
    return max(default, min(MAX_LEAD, 2.0 * worst + 0.1))


def execution_time(now_unix: float, lead: float = DEFAULT_LEAD) -> float:
    """`at` of a step command sent at `now_unix` (unix s)."""
    return now_unix + lead


class NeverAcknowledged(TypedDict):
    """An agent given up on (summary.json `never_acknowledged`): the command's kind and
    its first sequence number."""

    agent: int
    kind: str
    seq: int


@dataclass
class Tracked:
    """One step command, `order` to be carried out at `at` (unix s), and the agents that
    have not answered it yet."""

    order: Order
    at: float
    first_seq: int
    waiting: set[int]
    sent: dict[int, float]  # agent -> monotonic s of its last send
    tries: dict[int, int] = field(default_factory=dict)  # agent -> sends so far


@dataclass(frozen=True)
class Resend:
    """Send `order` again to `agent_id`, to be carried out at `at` (unix s; a retry)."""

    agent_id: int
    order: Order
    at: float


class CommandRetry:
    """Step commands until answered; `due` gives the retries, `never_acknowledged` the rest."""

    def __init__(self, retry_after: float = RETRY_AFTER, tries: int = TRIES) -> None:
        self.retry_after = retry_after
        self.tries = tries
        self._tracked: list[Tracked] = []
        self.retries = 0
        self.never_acknowledged: list[NeverAcknowledged] = []

    def sent(self, order: Order, at: float, seq: int, agents: set[int], now: float) -> None:
        """A step command `seq` of `order`, timed `at` (unix s), went to `agents`, to be
        carried out at `now` (monotonic s; the agents answer it then, so the first retry
        counts from there)."""
        if agents:
            sent, tries = dict.fromkeys(agents, now), dict.fromkeys(agents, 1)
            self._tracked.append(Tracked(order, at, seq, set(agents), sent, tries))

    def acked(self, agent_id: int, ack_seq: int) -> None:
        """An agent's status carries the ack of command `ack_seq`."""
        for entry in self._tracked:
            if agent_id in entry.waiting and ack_seq >= entry.first_seq:
                entry.waiting.discard(agent_id)
        self._tracked = [entry for entry in self._tracked if entry.waiting]

    def due(self, now: float, delays: Mapping[int, float] | None = None) -> list[Resend]:
        """The retries to send now (each counted as a send); agents out of tries are given up.

        `delays`: each agent's reported command delay (s, status `command_delay`). Its
        answer takes about as long to come back as its commands take to arrive, so an agent
        is waited for `retry_after` + twice its delay (at most MAX_LEAD more) before a retry:
        a slow link is not mistaken for a lost command."""
        resends: list[Resend] = []
        delays = delays or {}
        for entry in self._tracked:
            for agent_id in sorted(entry.waiting):
                slow = min(MAX_LEAD, 2.0 * max(0.0, delays.get(agent_id, 0.0)))
                if now - entry.sent[agent_id] < self.retry_after + slow:
                    continue
                if entry.tries[agent_id] >= self.tries:
                    entry.waiting.discard(agent_id)
                    self.never_acknowledged.append(NeverAcknowledged(
                        agent=agent_id, kind=entry.order.kind, seq=entry.first_seq))
                    continue
                entry.tries[agent_id] += 1
                entry.sent[agent_id] = now
                self.retries += 1
                resends.append(Resend(agent_id, entry.order, entry.at))
        self._tracked = [entry for entry in self._tracked if entry.waiting]
        return resends

    @property
    def waiting(self) -> dict[int, int]:
        """agent -> how many step commands it has not answered yet."""
        counts: dict[int, int] = {}
        for entry in self._tracked:
            for agent_id in entry.waiting:
                counts[agent_id] = counts.get(agent_id, 0) + 1
        return counts
