"""One refused request of a mission order, as a run directory records it (summary.json
`refused`), the same for a simulation and a flight."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Refusal:
    """A request refused for agent `agent` (by its lifecycle, or by the ground station before
    sending): at mission time `t` (s), from step `step` (its index; None: the mission start)
    named `name`, a request of `kind`, and why (`reason`)."""

    t: float
    step: int | None
    name: str
    agent: int
    kind: str
    reason: str

    def as_json(self) -> dict[str, object]:
        return {"t": round(self.t, 4), "step": self.step, "name": self.name,
                "agent": self.agent, "kind": self.kind, "reason": self.reason}


__all__ = ["Refusal"]
