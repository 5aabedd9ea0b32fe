"""What you rehearse is what you fly: the demo mission flown on the SITL stub (onboard
agents and ground station, real processes, the shipped timeouts) and rehearsed over five
seeds (the same code on virtual time), held to the parity bounds (tests/parity/bounds.py:
the same steps in the same order, each within 2 s; min d_min and mean d_avgmin within
10 % of the seeds' range; the final centre of mass within 1.5 m of a seed's; no refusal).
The rehearsal in turn agrees with the simulator (tests/rehearsal/test_parity.py), and the
other parity missions are rehearsed there.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.ground.flight_logs import assert_no_traceback
from tests.parity import missions
from tests.parity.bounds import SEEDS, assert_parity
from tests.parity.flights import fly
from tests.rehearsal.test_parity import rehearse

pytestmark = [pytest.mark.integration, pytest.mark.slow]

FLIGHT_TIMEOUT = 600.0  # s for the flight to end (generous: a loaded 2-core machine)


@pytest.mark.timeout(900)
def test_the_demo_flies_what_its_rehearsal_rehearsed(tmp_path: Path) -> None:
    data = missions.demo()
    rehearsals = [rehearse(data, tmp_path / f"rehearsal-{seed}", seed) for seed in SEEDS]
    flight = fly("demo", data, tmp_path / "flight", FLIGHT_TIMEOUT)
    assert_no_traceback(flight.out)
    assert_parity("demo flown", flight.summary(), rehearsals)
