"""The parity missions' vehicle: the SITL stub's fleet settings in a mission's `sim:`
section, and a mission simulated (in-process) for the parity tests.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from visswarm_fly.mission.loader import load_mission
from visswarm_fly.sim.runner import Simulation

# The SITL stub's default vehicle (`visswarm-fly sitl`, what the demo flies and a rehearsal
# models): a 0.1 s first-order thrust lag, no wind, its ground holds with friction.
STUB_VEHICLE: dict[str, Any] = {"lag": 0.1, "ground_friction": True}


def with_stub_vehicle(data: dict[str, Any]) -> dict[str, Any]:
    """The mission with the stub's vehicle settings in its `sim:` section."""
    return {**data, "sim": {**data.get("sim", {}), **STUB_VEHICLE}}


def simulate(data: dict[str, Any], out: Path) -> dict[str, Any]:
    """The same mission in the simulator; its summary."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "mission.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return dict(Simulation(load_mission(path), out / "run", plots=False).run().summary)
