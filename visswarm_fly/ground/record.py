"""The flight record: every command that reached the swarm, who sent it, who answered, and
what the flight's outcome was. Pure: the station feeds it commands and statuses with the
times; nothing here reads a clock or the network.

What goes in (`entries`, in the order seen):

- every command put on cmd/<id>, cmd/all or mission by this ground station (`own`) or by
  any other process (a one-shot `mission land` in another terminal, a second ground
  station): heartbeats are left out (2 Hz keep-alive), a mission hand-out once per text;
- each agent's acknowledgement of a command (its status carries the `seq` and `kind` of
  the last command it handled, accepted or refused with the reason);
- an agent's own failsafe (its state became `failsafe`, with its `last_error` as the
  reason) and any new `last_error` an agent reports (`agent_error`);
- an agent's key heard from two processes at once (`key_in_use_twice`, once per agent):
  from an agent's status (`compromised`) or the station's own poses.

An agent's text (its error, a refusal's reason) is kept and logged through
`textsafe.printable`: no line of the record or of ground.log can carry a control sequence.

Outcome names and the exit status of `mission run` (`EXIT_STATUS`), first match wins:

    failed              1  a phase failed (agents not ready, a timeout, a refusal)
    aborted             3  Ctrl-C / SIGTERM at the ground station, or an `abort` from anywhere
    landed by operator  4  a `land` from another process (e.g. `mission land`)
    failsafe            5  an agent went into failsafe and was not resumed
    completed           0  the mission ran to its end (1 instead if not everyone was seen
                           landed and disarmed)
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from visswarm_fly.fadar.messages import Ack, Command, Status
from visswarm_fly.fadar.speakers import key_in_use_text
from visswarm_fly.orders import Heartbeat, MissionHandOut, order_fields
from visswarm_fly.rundir.refusals import Refusal
from visswarm_fly.textsafe import printable

MAX_ENTRIES = 2000  # a sender that floods the swarm must not grow the record without bound
ACK_TRIES = 20  # statuses (~10 s at 2 Hz) an ack waits for its command to be recorded
_FIELDS = ("altitude", "position", "here", "direction", "on", "speed")

EXIT_STATUS = {
    "completed": 0,
    "failed": 1,
    "aborted": 3,
    "landed by operator": 4,
    "failsafe": 5,
}


@dataclass
class Entry:
    """One line of the record. `t`: mission time (s, None before the swarm was on);
    `stamp`: the sender's unix time (s); `acks`: agent id -> (accepted, reason)."""

    index: int
    t: float | None
    stamp: float
    phase: str
    sender: str
    kind: str
    target: int | str
    own: bool
    seq: int | None = None
    fields: dict[str, object] = field(default_factory=dict)  # as JSON (lists, not tuples)
    reason: str = ""
    acks: dict[int, tuple[bool, str]] = field(default_factory=dict)

    def addressed(self, agent_id: int) -> bool:
        return self.target == "all" or self.target == agent_id

    def as_json(self) -> dict[str, object]:
        data: dict[str, object] = {
            "t": None if self.t is None else round(self.t, 3),
            "stamp": round(self.stamp, 3),
            "phase": self.phase,
            "sender": self.sender,
            "own": self.own,
            "kind": self.kind,
            "target": self.target,
        }
        if self.seq is not None:
            data["seq"] = self.seq
        if self.fields:
            data["fields"] = self.fields
        if self.reason:
            data["reason"] = self.reason
        if self.seq is not None:
            data["acks"] = {
                str(i): {"accepted": ok, "reason": why}
                for i, (ok, why) in sorted(self.acks.items())
            }
        return data


class FlightRecord:
    """Commands, acknowledgements and agents' failsafes of one flight."""

    def __init__(self) -> None:
        self.entries: list[Entry] = []
        self.left_out = 0
        self._hand_outs: set[tuple[str, str]] = set()  # (sender, hash) already recorded
        self._states: dict[int, str] = {}
        self._errors: dict[int, str] = {}
        self._acked: dict[int, tuple[int, str]] = {}  # agent -> (seq, kind) already matched
        # agent -> (seq, kind) of an ack whose command is not (yet) recorded, and how many
        # statuses have carried it: its command may still be on its way to us (another
        # process's command and the agent's answer to it race each other over the network).
        self._unmatched: dict[int, tuple[tuple[int, str], int]] = {}
        self.compromised: dict[int, str] = {}  # agent id -> who first heard its key twice

    def _add(self, entry: Entry) -> Entry | None:
        if len(self.entries) >= MAX_ENTRIES:
            self.left_out += 1
            return None
        self.entries.append(entry)
        return entry

    def command(self, command: Command, own: bool, t: float | None, phase: str) -> Entry | None:
        """Note a command seen on the network (or sent by us); the entry, or None when it
        is not recorded (a heartbeat, a repeated hand-out, the record full)."""
        order = command.order
        if isinstance(order, Heartbeat):
            return None
        carried = order_fields(order)
        fields = {k: carried[k] for k in _FIELDS if k in carried}
        if isinstance(order, MissionHandOut):
            key = (command.sender, order.mission_hash)
            if key in self._hand_outs:
                return None
            self._hand_outs.add(key)
            fields = {"mission_hash": order.mission_hash}
        fields = {k: list(v) if isinstance(v, tuple) else v for k, v in fields.items()}
        return self._add(
            Entry(
                len(self.entries),
                t,
                command.stamp,
                phase,
                command.sender,
                command.kind,
                command.target,
                own,
                command.seq,
                fields,
            )
        )

    def status(self, status: Status, t: float | None, phase: str) -> list[str]:
        """Note one agent status: its acknowledgement, a failsafe, a new error. Returns the
        lines worth logging."""
        lines: list[str] = []
        agent = status.id
        ack = status.ack
        if ack is not None and self._acked.get(agent) != (ack.seq, ack.kind):
            lines += self._match_ack(agent, ack)
        before = self._states.get(agent)
        self._states[agent] = status.state
        error = printable(status.last_error)
        if status.state == "failsafe" and before != "failsafe":
            reason = error or "no reason given"
            self._add(Entry(len(self.entries), t, status.stamp, phase, f"agent-{agent}",
                            "failsafe", agent, False, reason=reason))
            lines.append(
                f"agent {agent} in failsafe: {reason}; "
                f"`visswarm-fly mission resume {agent}` takes it back when it is safe"
            )
        elif error and _shape(error) != self._errors.get(agent, ""):
            self._add(Entry(len(self.entries), t, status.stamp, phase, f"agent-{agent}",
                            "agent_error", agent, False, reason=error))
            lines.append(f"agent {agent} ({printable(status.state)}): {error}")
        self._errors[agent] = _shape(error)
        heard_by = f"agent-{agent}"
        lines += self.key_in_use_twice(status.compromised, heard_by, t, status.stamp, phase)
        return lines

    def key_in_use_twice(
        self, ids: tuple[int, ...], heard_by: str, t: float | None, stamp: float, phase: str
    ) -> list[str]:
        """`heard_by` hears the keys of `ids` from two processes at once: each agent's
        first report is recorded; the lines worth logging."""
        lines = []
        for agent in ids:
            if agent in self.compromised:
                continue
            self.compromised[agent] = heard_by
            text = key_in_use_text((agent,))
            entry = Entry(len(self.entries), t, stamp, phase, heard_by, "key_in_use_twice",
                          agent, False, reason=text)
            self._add(entry)
            lines.append(f"COMPROMISED KEY, heard by {heard_by}: {text}")
        return lines

    def _match_ack(self, agent: int, ack: Ack) -> list[str]:
        """Put an agent's ack on its command's entry; an ack whose command has not reached
        us is tried again with the agent's next statuses (up to ACK_TRIES of them)."""
        key = (ack.seq, ack.kind)
        for entry in reversed(self.entries):
            if entry.seq == ack.seq and entry.kind == ack.kind and entry.addressed(agent):
                self._acked[agent] = key
                self._unmatched.pop(agent, None)
                if agent in entry.acks:
                    return []
                reason = printable(ack.reason)
                entry.acks[agent] = (ack.accepted, reason)
                verdict = "accepted" if ack.accepted else "refused"
                return [f"agent {agent}: {entry.kind} from {entry.sender} {verdict}"
                        + (f": {reason}" if reason else "")]
        seen, tries = self._unmatched.get(agent, (key, 0))
        tries = tries + 1 if seen == key else 1
        if tries >= ACK_TRIES:  # not a command we record (or never seen): stop looking
            self._acked[agent] = key
            self._unmatched.pop(agent, None)
        else:
            self._unmatched[agent] = (key, tries)
        return []

    # ------------------------------------------------------------------ verdicts

    def others(self, kind: str) -> list[Entry]:
        """Commands of `kind` that another process sent."""
        return [e for e in self.entries if e.kind == kind and not e.own and e.seq is not None]

    def unresolved_failsafes(self) -> list[int]:
        """Agents whose last failsafe was not followed by an accepted `resume`."""
        agents: list[int] = []
        for entry in self.entries:
            if entry.kind != "failsafe":
                continue
            agent = int(entry.target)
            resumed = any(
                e.kind == "resume" and e.acks.get(agent, (False, ""))[0]
                for e in self.entries[entry.index + 1 :]
            )
            if resumed:
                agents = [a for a in agents if a != agent]
            elif agent not in agents:
                agents.append(agent)
        return agents

    def refusals(self, orders: Mapping[int, tuple[int | None, str, float]]) -> list[Refusal]:
        """The refused acknowledgements of our own commands that carried a mission order:
        `orders` maps a command's seq to (step index or None for the start, name, fire
        time s). One entry per refusing agent, the same fields as the simulator's
        summary.json `refused`: {t, step, name, agent, kind, reason}."""
        refused: list[Refusal] = []
        for entry in self.entries:
            if not entry.own or entry.seq is None or entry.seq not in orders:
                continue
            step, name, fired = orders[entry.seq]
            t = fired if entry.t is None else entry.t
            for agent, (accepted, reason) in sorted(entry.acks.items()):
                if not accepted:
                    refused.append(Refusal(t=round(t, 4), step=step, name=name, agent=agent,
                                           kind=entry.kind, reason=reason))
        return refused

    def as_json(self) -> list[dict[str, object]]:
        return [entry.as_json() for entry in self.entries]


def _shape(error: str) -> str:
    """An error without its numbers: "silent for 5.3 s" and "silent for 5.8 s" are one."""
    return re.sub(r"[0-9][0-9.]*", "#", error)


def outcome(record: FlightRecord, failed: bool, interrupted: bool) -> str:
    """The flight's outcome name (see the module docstring for the order)."""
    if failed:
        return "failed"
    if interrupted or record.others("abort"):
        return "aborted"
    if record.others("land"):
        return "landed by operator"
    if record.unresolved_failsafes():
        return "failsafe"
    return "completed"


def exit_status(name: str, landed: bool) -> int:
    """`mission run`'s exit status for outcome `name` (a completed flight not seen landed: 1)."""
    if name == "completed" and not landed:
        return EXIT_STATUS["failed"]
    return EXIT_STATUS[name]
